# ratbrdf batch as a Kubernetes Indexed Job: one pod per shard.
#
#   kubectl apply -f batch-indexed-job.yaml
#
# Every pod runs `ratbrdf batch --shard auto`, which reads the pod's
# JOB_COMPLETION_INDEX (set by Kubernetes) and RATBRDF_SHARD_COUNT (set
# below: keep it equal to `completions`). The manifest and data come from the
# `materials` volume; the outputs go to the `results` volume, which every pod
# must see (a ReadWriteMany claim). A pod that fails is retried with the same
# index and redoes only its unfinished jobs. When the Job completes:
#
#   kubectl run ratbrdf-merge --rm -i --restart=Never --image=... -- \
#     ratbrdf batch merge /results --pack /results/materials.rbpack
#
# (with the same volume), or merge a copy of the results anywhere.
apiVersion: batch/v1
kind: Job
metadata:
  name: ratbrdf-batch
spec:
  completionMode: Indexed
  completions: 3
  parallelism: 3
  backoffLimit: 6
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: ratbrdf
          # Any image with the ratbrdf binary on its PATH (e.g. built with
          # `cargo install --path .` on a Debian base).
          image: registry.example.org/ratbrdf:latest
          command: ["ratbrdf", "batch", "/materials/materials.toml", "-o", "/results", "--shard", "auto", "--threads", "2"]
          env:
            - name: RATBRDF_SHARD_COUNT
              value: "3"
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 8Gi
          volumeMounts:
            - name: materials
              mountPath: /materials
              readOnly: true
            - name: results
              mountPath: /results
      volumes:
        - name: materials
          persistentVolumeClaim:
            claimName: ratbrdf-materials
        - name: results
          persistentVolumeClaim:
            claimName: ratbrdf-results
