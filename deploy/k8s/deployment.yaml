apiVersion: apps/v1
kind: Deployment
metadata:
  name: uavsim-server
  labels:
    app.kubernetes.io/name: uavsim-server
    app.kubernetes.io/component: simulator
spec:
  # Each replica is an independent server: sessions live in one pod's memory
  # and are not shared or migrated. A trainer spreads its worlds over the
  # replicas through the headless Service (see README.md).
  replicas: 2
  revisionHistoryLimit: 3
  selector:
    matchLabels:
      app.kubernetes.io/name: uavsim-server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: uavsim-server
        app.kubernetes.io/component: simulator
      annotations:
        # For Prometheus setups that discover pods by annotation.
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
        prometheus.io/path: /metrics
    spec:
      # Longer than UAVSIM_SHUTDOWN_GRACE + the preStop pause.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: uavsim-server
      containers:
        - name: uavsim-server
          # A version, never :latest: with IfNotPresent a node would keep
          # whatever :latest it pulled first (kustomization.yaml sets it).
          image: uavsim-server:0.1.0
          imagePullPolicy: IfNotPresent
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9090
              protocol: TCP
          env:
            - name: UAVSIM_LISTEN
              value: "0.0.0.0:50051"
            - name: UAVSIM_LOG_FORMAT
              value: json
            - name: UAVSIM_LOG
              value: info
            - name: UAVSIM_SHUTDOWN_GRACE
              value: "5"
            - name: UAVSIM_METRICS_LISTEN
              value: "0.0.0.0:9090"
            # Caps that fit the memory limit below: worlds cost about 0.53 KiB
            # each (262,144 evade worlds: 137 MiB above an idle 8 MiB, release
            # build), so 1,048,576 worlds take about 550 MiB; unread replies
            # are capped at 512 MiB (the server's default, 2 GiB, would not fit).
            - name: UAVSIM_MAX_TOTAL_WORLDS
              value: "1048576"
            - name: UAVSIM_REPLY_BUDGET_TOTAL
              value: "536870912"
          resources:
            # Stepping is CPU-bound: large batches use every core the
            # container is given (tokio and rayon size their pools with
            # std::thread::available_parallelism, which honours the cgroup
            # CPU limit). Memory grows with live sessions x worlds; measure
            # your workload and raise the limit with UAVSIM_MAX_WORLDS.
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 1536Mi
          # Native gRPC probes (Kubernetes >= 1.27; 1.24-1.26 behind the
          # GRPCContainerProbe gate) call grpc.health.v1.Health/Check with
          # service "" on the pod IP. The server reports NOT_SERVING as soon as
          # it starts shutting down, so the pod leaves the Services' endpoints
          # before it stops.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 1
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            # Let endpoint removal reach kube-proxy and clients before SIGTERM.
            preStop:
              exec:
                command: ["sleep", "3"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
