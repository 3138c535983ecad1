# A spindle pipeline as a Kubernetes Indexed Job (Kubernetes 1.29 or later
# for backoffLimitPerIndex): pod K runs shard K of 50
# (`--shard auto` reads JOB_COMPLETION_INDEX, set by Kubernetes, and
# SPINDLE_SHARD_COUNT, set below: keep it equal to `completions`). Every pod
# mounts one ReadWriteMany volume holding the pipeline file, its inputs and
# the out_dir, so the shards share one cache and one set of Hive-partitioned
# tables. See deploy/README.md.
#   kubectl apply -f deploy/kubernetes/spindle-job.yaml
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: spindle-data
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 50Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: spindle-catalog
spec:
  completionMode: Indexed
  completions: 50
  parallelism: 50
  # A pod lost to its node or killed for memory is retried alone; exit code
  # 1 (the run could not start: bad pipeline or input) and 2 (the shard
  # completed and some items failed, recorded in errors/shard=K/) would end
  # the same way again, so they fail their index without a retry.
  backoffLimitPerIndex: 2
  maxFailedIndexes: 50
  podFailurePolicy:
    rules:
      - action: FailIndex
        onExitCodes:
          containerName: spindle
          operator: In
          values: [1, 2]
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: spindle
          image: spindle:0.1.0
          args: ["run", "/data/catalog/pipeline.toml", "--shard", "auto", "--jobs", "4", "--quiet"]
          env:
            - name: SPINDLE_SHARD_COUNT
              value: "50"
          resources:
            requests:
              cpu: "4"
              memory: 4Gi
            limits:
              memory: 4Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: spindle-data
