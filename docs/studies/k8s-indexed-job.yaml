# dynservo sweep as a Kubernetes Indexed Job: pod index i runs shard i+1 of N,
# all pods write into one ReadWriteMany PersistentVolumeClaim; a second Job merges.
#
# Edit: image (one with `dynservo` and /bin/sh), storageClassName / size,
# spec.completions AND the SHARDS env (both = N), parallelism, cpu requests,
# OUT (one directory per study on the volume).
#
#   kubectl create configmap dynservo-study --from-file=study.toml=my-study.toml
#   kubectl apply -f k8s-indexed-job.yaml -l app.kubernetes.io/component!=merge
#   kubectl wait --for=condition=complete --timeout=24h job/dynservo-sweep
#   kubectl apply -f k8s-indexed-job.yaml -l app.kubernetes.io/component=merge
#   kubectl wait --for=condition=complete --timeout=1h job/dynservo-sweep-merge
#   kubectl logs job/dynservo-sweep-merge
# (If the sweep Job fails instead, `kubectl wait` above times out: check
# `kubectl get job dynservo-sweep -o jsonpath='{.status.failedIndexes}'`.
# Re-run: delete the Job and apply it again; --resume keeps finished work.)
#
# Retries and preemption: a failed or evicted pod is replaced by a new pod for
# the SAME index (backoffLimitPerIndex), running the same command with --resume,
# which is a no-op on a fresh volume and otherwise runs only the cases missing
# from that shard. Evictions/preemptions (DisruptionTarget) do not count against
# the backoff limit; podReplacementPolicy: Failed waits until the old pod is
# fully gone, so two pods never write the same shard at once.
#
# Tested WITHOUT a cluster (none available where this was written): the manifests
# were schema-validated (kubernetes-validate --strict, Kubernetes 1.29-1.37;
# backoffLimitPerIndex and podReplacementPolicy need 1.29+) and the two
# marked commands below were run by docs/studies/simulate.sh k8s with
# JOB_COMPLETION_INDEX=0..N-1 and SHARDS=N set as the Job sets them.
# See docs/STUDIES.md, "Running a sweep on a cluster".
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dynservo-results
  labels: {app.kubernetes.io/name: dynservo, app.kubernetes.io/component: storage}
spec:
  accessModes: [ReadWriteMany]          # pods on different nodes share it
  # storageClassName: nfs-client        # an RWX-capable class (NFS, CephFS, EFS, ...)
  resources:
    requests:
      storage: 10Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dynservo-sweep
  labels: {app.kubernetes.io/name: dynservo, app.kubernetes.io/component: sweep}
spec:
  completionMode: Indexed
  completions: 8                        # N shards; keep equal to SHARDS below
  parallelism: 4                        # pods running at once
  backoffLimitPerIndex: 3               # retries per shard (needs restartPolicy: Never)
  maxFailedIndexes: 8                   # let the other shards finish; merge tells what is missing
  podReplacementPolicy: Failed
  podFailurePolicy:
    rules:
      - action: Ignore                  # preempted / evicted / drained: retry for free
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
  template:
    metadata:
      labels: {app.kubernetes.io/name: dynservo, app.kubernetes.io/component: sweep}
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: registry.example.com/dynservo:latest
          env:
            - name: SHARDS
              value: "8"                # = spec.completions
            - name: SWEEP
              value: /study/study.toml
            - name: OUT
              value: /results/study
            - name: CPUS                # --jobs = the CPUs requested below
              valueFrom:
                resourceFieldRef: {containerName: shard, resource: requests.cpu, divisor: "1"}
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              # >>> shard command (simulate.sh runs these lines)
              exec "${DYNSERVO:-dynservo}" sweep "$SWEEP" --shard "$((JOB_COMPLETION_INDEX + 1))/$SHARDS" --jobs "$CPUS" --out "$OUT" --resume --quiet
              # <<< shard command
          resources:
            requests: {cpu: "4", memory: 2Gi}
            limits: {memory: 4Gi}
          volumeMounts:
            - {name: study, mountPath: /study, readOnly: true}
            - {name: results, mountPath: /results}
      volumes:
        - name: study
          configMap: {name: dynservo-study}
        - name: results
          persistentVolumeClaim: {claimName: dynservo-results}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dynservo-sweep-merge
  labels: {app.kubernetes.io/name: dynservo, app.kubernetes.io/component: merge}
spec:
  backoffLimit: 0                       # exit 1 = cases missing: retrying will not help
  template:
    metadata:
      labels: {app.kubernetes.io/name: dynservo, app.kubernetes.io/component: merge}
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/dynservo:latest
          env:
            - name: OUT
              value: /results/study     # same as the sweep Job
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              # >>> merge command (simulate.sh runs these lines)
              exec "${DYNSERVO:-dynservo}" sweep merge "$OUT"
              # <<< merge command
          resources:
            requests: {cpu: "1", memory: 2Gi}
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: dynservo-results}
