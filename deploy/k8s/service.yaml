# One stable address for clients that use a single server: a gRPC client
# keeps one HTTP/2 connection, so all of its calls go to the pod that
# connection reached (L4 balancing). Sessions are pod-local: a client must
# reach the same pod for a whole session, which one connection guarantees.
apiVersion: v1
kind: Service
metadata:
  name: uavsim-server
  labels:
    app.kubernetes.io/name: uavsim-server
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: uavsim-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: kubernetes.io/h2c
