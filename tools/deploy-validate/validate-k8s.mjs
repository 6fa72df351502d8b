// Validates rendered Kubernetes manifests (multi-document YAML, e.g. `kubectl kustomize` output)
// offline:
//  1. every object against its Kubernetes OpenAPI schema (kubernetes-models: ajv validators
//     generated from the Kubernetes OpenAPI spec), CRDs (ServiceMonitor) against the CRD's
//     openAPIV3Schema (@kubernetes-models/prometheus-operator, @kubernetes-models/cert-manager). An object of a kind with no
//     schema here is an error, never skipped silently.
//  2. what the API server or the cluster would refuse or get wrong but a schema cannot say:
//     selectors that match no pod template, references to objects that are not rendered,
//     containers without resources or gRPC probes, pods that may run as root.
// Usage: node validate-k8s.mjs NAME=FILE.yaml ...   Prints one line per object; exit 1 on any error.
import { readFileSync } from "node:fs";
import { parseAllDocuments } from "yaml";
import { unknownFields } from "./strict-fields.mjs";

const kModules = {
  v1: "kubernetes-models/v1",
  "apps/v1": "kubernetes-models/apps/v1",
  "policy/v1": "kubernetes-models/policy/v1",
  "autoscaling/v2": "kubernetes-models/autoscaling/v2",
  "networking.k8s.io/v1": "kubernetes-models/networking.k8s.io/v1",
  "batch/v1": "kubernetes-models/batch/v1",
  "rbac.authorization.k8s.io/v1": "kubernetes-models/rbac.authorization.k8s.io/v1",
  "monitoring.coreos.com/v1": "@kubernetes-models/prometheus-operator/monitoring.coreos.com/v1",
  "cert-manager.io/v1": "@kubernetes-models/cert-manager/cert-manager.io/v1",
};

const strictSkipped = new Set();

async function schemaErrors(obj) {
  const mod = kModules[obj.apiVersion];
  if (!mod) return [`no schema for apiVersion ${obj.apiVersion}`];
  const classes = await import(mod);
  const Kind = classes[obj.kind];
  if (!Kind) return [`no schema for ${obj.apiVersion} ${obj.kind}`];
  try {
    new Kind(obj).validate();
  } catch (e) {
    return [String(e.message || e)];
  }
  // The schema allows unknown fields: catch misspelt ones (core kinds; CRDs are not walked).
  const unknown = unknownFields(mod, obj);
  if (unknown === null) strictSkipped.add(`${obj.apiVersion} ${obj.kind}`);
  return unknown || [];
}

const matches = (selector, labels) =>
  Object.entries(selector || {}).every(([k, v]) => (labels || {})[k] === v);

function podSpecChecks(obj, errs) {
  const tpl = obj.spec?.template;
  if (!tpl) return;
  const sel = obj.spec.selector?.matchLabels;
  if (!sel || !matches(sel, tpl.metadata?.labels)) {
    errs.push(`spec.selector ${JSON.stringify(sel)} does not match the template's labels`);
  }
  const pod = tpl.spec || {};
  if (pod.securityContext?.runAsNonRoot !== true) {
    errs.push("pod securityContext.runAsNonRoot is not true");
  }
  const volumes = new Set((pod.volumes || []).map((v) => v.name));
  for (const c of pod.containers || []) {
    const where = `container ${c.name}`;
    for (const r of ["requests", "limits"]) {
      for (const q of ["cpu", "memory"]) {
        if (c.resources?.[r]?.[q] === undefined) errs.push(`${where}: no resources.${r}.${q}`);
      }
    }
    const ports = new Set((c.ports || []).map((p) => p.containerPort));
    for (const probe of ["readinessProbe", "livenessProbe"]) {
      const p = c[probe];
      if (!p?.grpc) errs.push(`${where}: ${probe} is not a gRPC probe`);
      else if (!ports.has(p.grpc.port)) {
        errs.push(`${where}: ${probe} port ${p.grpc.port} is not a container port`);
      }
    }
    if (c.securityContext?.allowPrivilegeEscalation !== false) {
      errs.push(`${where}: allowPrivilegeEscalation is not false`);
    }
    for (const m of c.volumeMounts || []) {
      if (!volumes.has(m.name)) errs.push(`${where}: mounts volume '${m.name}' the pod lacks`);
      // The kubelet updates a Secret's files by swapping the mounted directory; a subPath mount
      // keeps the old file for the pod's life, so a renewed certificate would never arrive.
      const v = (pod.volumes || []).find((x) => x.name === m.name);
      if (v?.secret && m.subPath !== undefined) {
        errs.push(`${where}: mounts Secret volume '${m.name}' with subPath: rotations never reach it`);
      }
    }
  }
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node validate-k8s.mjs NAME=FILE.yaml ...");
  process.exit(2);
}
let failures = 0;
for (const arg of files) {
  const [name, file] = arg.includes("=") ? arg.split("=", 2) : [arg, arg];
  const docs = parseAllDocuments(readFileSync(file, "utf8"));
  const objs = [];
  for (const d of docs) {
    if (d.errors.length) {
      console.log(`FAIL ${name}: YAML: ${d.errors[0].message}`);
      failures++;
      continue;
    }
    const o = d.toJS();
    if (o) objs.push(o);
  }
  const byKind = (k) => objs.filter((o) => o.kind === k);
  const names = (k) => new Set(byKind(k).map((o) => o.metadata?.name));
  const templates = [...byKind("Deployment"), ...byKind("StatefulSet"), ...byKind("DaemonSet")];
  const podLabels = templates.map((o) => o.spec?.template?.metadata?.labels || {});
  const configMaps = names("ConfigMap");
  // Secrets a pod may mount: rendered ones and those cert-manager makes from a Certificate.
  const secrets = new Set([...names("Secret"), ...byKind("Certificate").map((c) => c.spec?.secretName)]);
  const issuers = names("Issuer");
  const deployments = names("Deployment");
  for (const o of objs) {
    const id = `${o.apiVersion} ${o.kind} ${o.metadata?.namespace ?? "-"}/${o.metadata?.name}`;
    const errs = await schemaErrors(o);
    if (errs.length === 0) {
      podSpecChecks(o, errs);
      if (o.kind === "Service" && o.spec?.selector) {
        if (!podLabels.some((l) => matches(o.spec.selector, l))) {
          errs.push(`selector ${JSON.stringify(o.spec.selector)} matches no pod template`);
        }
      }
      if (o.kind === "PodDisruptionBudget" || o.kind === "NetworkPolicy") {
        const sel = o.kind === "NetworkPolicy" ? o.spec.podSelector : o.spec.selector;
        if (!podLabels.some((l) => matches(sel?.matchLabels, l))) {
          errs.push(`selector ${JSON.stringify(sel)} matches no pod template`);
        }
      }
      if (o.kind === "Certificate") {
        const r = o.spec.issuerRef;
        if ((r.kind ?? "Issuer") === "Issuer" && !issuers.has(r.name)) {
          errs.push(`issuerRef Issuer/${r.name} is not rendered`);
        }
      }
      if (o.kind === "Issuer" && o.spec?.ca && !secrets.has(o.spec.ca.secretName)) {
        errs.push(`ca.secretName ${o.spec.ca.secretName} is no Certificate's secret`);
      }
      if (o.kind === "HorizontalPodAutoscaler") {
        const t = o.spec.scaleTargetRef;
        if (t.kind !== "Deployment" || !deployments.has(t.name)) {
          errs.push(`scaleTargetRef ${t.kind}/${t.name} is not rendered`);
        }
        if (o.spec.minReplicas > o.spec.maxReplicas) {
          errs.push(`minReplicas ${o.spec.minReplicas} > maxReplicas ${o.spec.maxReplicas}`);
        }
      }
      for (const v of o.spec?.template?.spec?.volumes || []) {
        if (v.configMap && !configMaps.has(v.configMap.name)) {
          errs.push(`volume ${v.name}: ConfigMap ${v.configMap.name} is not rendered`);
        }
        if (v.secret && !secrets.has(v.secret.secretName)) {
          errs.push(`volume ${v.name}: Secret ${v.secret.secretName} is neither rendered nor a Certificate's`);
        }
      }
    }
    if (errs.length) {
      failures++;
      for (const e of errs) console.log(`FAIL ${name}: ${id}: ${e}`);
    } else {
      console.log(`ok   ${name}: ${id}`);
    }
  }
  if (objs.length === 0) {
    console.log(`FAIL ${name}: no objects rendered`);
    failures++;
  }
}
if (strictSkipped.size) {
  console.log(`note unknown-field check not applied to ${[...strictSkipped].join(", ")} (no field list; schema checked)`);
}
if (failures) {
  console.log(`validate-k8s: ${failures} object(s) failed`);
  process.exit(1);
}
console.log("validate-k8s: all objects valid");
