# Voluntary disruptions (node drains) take one replica at a time. Sessions on
# an evicted pod are lost; trainers reconnect and create new ones.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: uavsim-server
  labels:
    app.kubernetes.io/name: uavsim-server
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: uavsim-server
