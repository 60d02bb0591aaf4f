# ratbrdf batch as a Kubernetes Indexed Job: one pod per shard.
#
#   kubectl apply -f batch-indexed-job.yaml
#
# Every pod runs `ratbrdf batch --shard auto`, which reads the pod's
# JOB_COMPLETION_INDEX (set by Kubernetes) and RATBRDF_SHARD_COUNT (set
# below: keep it equal to `completions`). The manifest and data come from the
# `materials` volume; the outputs go to the `results` volume, which every pod
# must see (a ReadWriteMany claim). When no pod is left running (the Job
# is Complete, or Failed when an index had failed jobs):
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
  # A pod killed or evicted is retried with its index (up to 3 times), and
  # redoes only the jobs it had not finished. Exit status 1 means that some
  # of its jobs failed (bad data, settings a file cannot take: `batch status`
  # has the messages): a retry would fail the same way, so that index is
  # marked failed and the other indexes go on (Kubernetes 1.29 or later).
  backoffLimitPerIndex: 3
  podFailurePolicy:
    rules:
      - action: FailIndex
        onExitCodes:
          containerName: ratbrdf
          operator: In
          values: [1]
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
