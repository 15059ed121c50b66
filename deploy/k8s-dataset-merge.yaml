# Merge and verify the shards written by deploy/k8s-dataset.yaml (apply once that Job completed).
apiVersion: batch/v1
kind: Job
metadata:
  name: handfit-dataset-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: handfit:latest
          workingDir: /opt/handfit
          command: ["/bin/sh", "-c"]
          args:
            - >-
              build/bin/handfit dataset merge --out /data/handfit-default &&
              build/bin/handfit dataset verify /data/handfit-default --jobs 2
          resources:
            requests: {cpu: "2", memory: 2Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: handfit-datasets}
