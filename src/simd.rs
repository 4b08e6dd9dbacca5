//! Run-time choice between the portable and the AVX2 kernels.
//!
//! The hot loops of the renderer (`render::Renderer`'s rasterizer, the
//! edge and cover runs of `render::raster`, the texel gathers of
//! `render::texture`) and of the motion pipeline (smoothing, derivatives,
//! moment accumulation, warps, FOE sign count) each exist in a portable
//! form and in an AVX2 form (the same code compiled for AVX2, or explicit
//! intrinsics doing the same operations in the same order, no FMA). Both
//! give bit-identical results; `simd_tests` (in `src/simd_tests.rs`) runs
//! every kernel both ways on real inputs and compares the bits.
//!
//! Every kernel asks [`avx2`] which form to run:
//! - the process default is AVX2 when the CPU has it, unless the environment
//!   variable `DYNSERVO_SIMD=portable` forces the portable kernels everywhere
//!   (`auto` or unset: detect; any other value is reported on stderr once and
//!   treated as `auto`). It is read once and cached.
//! - [`with_level`] overrides it for the current thread, so that a test can
//!   run a kernel both ways in one process.
//!
//! AVX2 is never selected on a CPU without it, whatever was asked.

use std::cell::Cell;
use std::sync::OnceLock;

/// Which kernels to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Level {
    /// The portable kernels (plain Rust, compiled for the baseline target).
    Portable,
    /// The AVX2 kernels (taken only if the CPU supports AVX2).
    Avx2,
}

/// The environment variable that selects the process default.
pub(crate) const ENV_VAR: &str = "DYNSERVO_SIMD";

/// Whether the CPU supports AVX2 (false off x86-64; detection is cached by
/// the standard library).
#[inline]
pub(crate) fn cpu_has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The level asked for by a value of [`ENV_VAR`] (`None` = unset) on a CPU
/// with (`cpu_avx2`) or without AVX2, and the warning to print when the
/// value is not understood.
pub(crate) fn level_from_env(
    value: Option<&std::ffi::OsStr>,
    cpu_avx2: bool,
) -> (Level, Option<String>) {
    let detected = if cpu_avx2 {
        Level::Avx2
    } else {
        Level::Portable
    };
    match value.map(|v| v.to_str()) {
        None | Some(Some("auto")) => (detected, None),
        Some(Some("portable")) => (Level::Portable, None),
        Some(_) => {
            let shown = value.unwrap_or_default().to_string_lossy();
            let warning = format!("{ENV_VAR}={shown} not understood (portable|auto); using auto");
            (detected, Some(warning))
        }
    }
}

/// The process default: [`ENV_VAR`] read once (warning on stderr if it is
/// not understood), AVX2 only if the CPU has it.
fn default_level() -> Level {
    static DEFAULT: OnceLock<Level> = OnceLock::new();
    *DEFAULT.get_or_init(|| {
        let value = std::env::var_os(ENV_VAR);
        let (level, warning) = level_from_env(value.as_deref(), cpu_has_avx2());
        if let Some(w) = warning {
            eprintln!("{w}");
        }
        level
    })
}

thread_local! {
    /// The override of [`with_level`] on this thread (`None` = default).
    static OVERRIDE: Cell<Option<Level>> = const { Cell::new(None) };
}

/// Restores the previous override when dropped (also while unwinding).
struct Restore(Option<Level>);

impl Drop for Restore {
    fn drop(&mut self) {
        OVERRIDE.with(|o| o.set(self.0));
    }
}

/// Runs `f` with the kernels of `level` on this thread (AVX2 still only if
/// the CPU has it), then restores the previous choice, also if `f` panics.
/// Structures that cache the choice at construction (the renderer, its
/// tile buffers and textures) follow the level in force when they are built.
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) fn with_level<R>(level: Level, f: impl FnOnce() -> R) -> R {
    let _restore = Restore(OVERRIDE.with(|o| o.replace(Some(level))));
    f()
}

/// The level in force on this thread: the [`with_level`] override, else the
/// process default.
#[inline]
pub(crate) fn level() -> Level {
    OVERRIDE.with(|o| o.get()).unwrap_or_else(default_level)
}

/// Whether the kernels may run their AVX2 forms: the level in force is
/// [`Level::Avx2`] and the CPU supports AVX2.
#[inline]
pub(crate) fn avx2() -> bool {
    level() == Level::Avx2 && cpu_has_avx2()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsStr;

    #[test]
    fn env_values_select_the_documented_level() {
        for cpu in [false, true] {
            let auto = if cpu { Level::Avx2 } else { Level::Portable };
            assert_eq!(level_from_env(None, cpu), (auto, None));
            assert_eq!(level_from_env(Some(OsStr::new("auto")), cpu), (auto, None));
            assert_eq!(
                level_from_env(Some(OsStr::new("portable")), cpu),
                (Level::Portable, None)
            );
            // Not understood: auto (never silently portable), with one warning line.
            let (l, w) = level_from_env(Some(OsStr::new("xyz")), cpu);
            assert_eq!(l, auto);
            assert_eq!(
                w.as_deref(),
                Some("DYNSERVO_SIMD=xyz not understood (portable|auto); using auto")
            );
            let (l, w) = level_from_env(Some(OsStr::new("avx2")), cpu);
            assert_eq!(l, auto);
            assert!(w.is_some_and(|w| !w.contains('\n')));
        }
    }

    #[test]
    fn with_level_overrides_and_restores_even_on_panic() {
        let outer = level();
        with_level(Level::Portable, || {
            assert_eq!(level(), Level::Portable);
            assert!(!avx2());
            with_level(Level::Avx2, || {
                assert_eq!(level(), Level::Avx2);
                // Never AVX2 on a CPU without it.
                assert_eq!(avx2(), cpu_has_avx2());
            });
            assert_eq!(level(), Level::Portable);
            let r = std::panic::catch_unwind(|| with_level(Level::Avx2, || panic!("boom")));
            assert!(r.is_err());
            assert_eq!(level(), Level::Portable, "not restored after a panic");
        });
        assert_eq!(level(), outer);
    }
}
