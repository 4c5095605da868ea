# Headless Service: DNS returns one A record per ready pod
# (uavsim-server-headless.<namespace>.svc.cluster.local), so a trainer can
# address every replica and spread its worlds across them.
apiVersion: v1
kind: Service
metadata:
  name: uavsim-server-headless
  labels:
    app.kubernetes.io/name: uavsim-server
spec:
  clusterIP: None
  # Only pods whose readiness probe passes are listed.
  publishNotReadyAddresses: false
  selector:
    app.kubernetes.io/name: uavsim-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: kubernetes.io/h2c
