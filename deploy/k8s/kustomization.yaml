apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

# kubectl apply -k deploy/k8s            (namespace: the current context's)
# namespace: uavsim                      # uncomment to pin one

resources:
  - deployment.yaml
  - service.yaml
  - service-headless.yaml
  - pdb.yaml

labels:
  - pairs:
      app.kubernetes.io/part-of: uavsim
    includeSelectors: false

# Point at your registry, e.g.
#   kustomize edit set image uavsim-server=registry.example.com/uavsim-server:0.1.0
images:
  - name: uavsim-server
    newTag: "0.1.0"

replicas:
  - name: uavsim-server
    count: 2
