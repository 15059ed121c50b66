# Generate a handfit dataset on Kubernetes: an Indexed Job runs one pod per shard
# (JOB_COMPLETION_INDEX = I of K = completions), then a second Job merges and verifies.
# Kubernetes does the distribution; handfit only needs `--shard I/K`. A pod that is evicted is
# restarted by the Job controller and continues with --resume.
#
#   kubectl apply -f deploy/k8s-dataset.yaml            # creates the PVC and the shard Job
#   kubectl wait --for=condition=complete job/handfit-dataset-shards --timeout=24h
#   kubectl apply -f deploy/k8s-dataset-merge.yaml      # merge + verify
#
# The image must contain a build of handfit at /opt/handfit (build/bin/handfit and the
# scenes/ folder of the same commit). The volume must be ReadWriteMany (shards write disjoint
# sample folders into the same dataset folder).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: handfit-datasets
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 200Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: handfit-dataset-shards
spec:
  completionMode: Indexed
  completions: 32        # K: number of shards
  parallelism: 8         # pods at once
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: handfit:latest
          workingDir: /opt/handfit
          command: ["/bin/sh", "-c"]
          args:
            - >-
              build/bin/handfit dataset --config scenes/datasets/default.json --count 100000
              --out /data/handfit-default --shard ${JOB_COMPLETION_INDEX}/32 --jobs 2 --resume --timing
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {cpu: "2", memory: 2Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: handfit-datasets}
