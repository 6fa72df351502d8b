#!/usr/bin/env bash
# Validates vrc's deployment files offline (no cluster, no container engine):
#   - every kustomize overlay renders (kubectl kustomize) and every rendered object passes the
#     Kubernetes OpenAPI schema (ServiceMonitor: the CRD's schema) plus cross-object checks
#     (tools/deploy-validate/validate-k8s.mjs);
#   - the robot and scene copies in deploy/k8s/base/files equal the project's data;
#   - the compose file passes `docker-compose config -q` (Debian's 1.29) and its nginx front
#     `nginx -t`, scales (no
#     container_name, no host ports on collisiond) and points the planner at dns:///collisiond;
#   - Prometheus configs and rules pass promtool (check config, check rules, test rules);
#   - the Grafana dashboard is what its generator makes, its queries parse, and every metric a
#     dashboard, rule or adapter rule names is one the services export.
#   - the real binaries start with the manifests' and the compose file's arguments (on loopback,
#     the ConfigMaps laid out as mounted; tests/deploy/smoke-args.sh) and hmi status sees them.
# Usage: tests/deploy/validate.sh [BUILD_DIR [BIN_DIR]]   (BUILD_DIR: compare the robot copy with
# the generated one in BUILD_DIR/share/vrc and run the binaries of BIN_DIR, default BUILD_DIR/bin;
# each skipped, with a note, when not built there).
# Needs: kubectl (v1.32), promtool (Debian: prometheus), docker-compose (Debian: 1.29), nginx, node and
# tools/deploy-validate/node_modules (scripts/install-deps.sh runs `npm ci` there).
set -uo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BUILD_DIR="${1:-}"
TOOLS="$ROOT/tools/deploy-validate"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
. "$ROOT/deploy/image/checks.sh"   # failed, checks, pass, fail, step
cd "$TOOLS"   # node resolves the packages (yaml, kubernetes-models) from here

need() {
  if ! command -v "$1" >/dev/null 2>&1; then
    echo "FAIL missing tool '$1' ($2): run scripts/install-deps.sh"
    exit 1
  fi
}
need kubectl "kubectl v1.32"
need promtool "Debian package prometheus"
need docker-compose "Debian package docker-compose"
need node "Debian package nodejs"
PATH="$PATH:/usr/sbin"   # nginx lives there; a user's PATH may lack it
need nginx "Debian package nginx-light"
if [ ! -d "$TOOLS/node_modules/kubernetes-models" ]; then
  echo "FAIL $TOOLS/node_modules missing: run scripts/install-deps.sh (npm ci there)"
  exit 1
fi

# --- Kubernetes -------------------------------------------------------------------------------
step "kubernetes: render every overlay and validate every object"
overlays=()
for dir in "$ROOT"/deploy/k8s/overlays/*/; do
  o="$(basename "$dir")"
  if kubectl kustomize "$dir" >"$TMP/k8s-$o.yaml" 2>"$TMP/k8s-$o.err"; then
    pass "kubectl kustomize deploy/k8s/overlays/$o ($(grep -c '^kind:' "$TMP/k8s-$o.yaml") objects)"
    overlays+=("$o=$TMP/k8s-$o.yaml")
  else
    fail "kubectl kustomize deploy/k8s/overlays/$o: $(head -c 600 "$TMP/k8s-$o.err")"
  fi
done
if [ ${#overlays[@]} -lt 2 ]; then fail "expected the overlays small and large, rendered ${#overlays[@]}"; fi
if [ ${#overlays[@]} -gt 0 ]; then
  if node "$TOOLS/validate-k8s.mjs" "${overlays[@]}" >"$TMP/validate-k8s.out" 2>&1; then
    pass "schema + cross-object checks: $(grep -c '^ok ' "$TMP/validate-k8s.out") objects (kubernetes-models OpenAPI schemas, prometheus-operator CRD schema)"
  else
    cat "$TMP/validate-k8s.out"
    fail "schema + cross-object checks (above)"
  fi
fi
# The validator's self-test: every object of broken-manifests.yaml has one mistake (wrong type,
# bad enum, misspelt field, selector mismatch, missing required field, CRD field of the wrong
# type, unknown kind, a Certificate whose Issuer is not rendered, a Secret mounted by subPath) and
# must be rejected.
broken="$ROOT/tests/deploy/broken-manifests.yaml"
node "$TOOLS/validate-k8s.mjs" "broken=$broken" >"$TMP/broken.out" 2>&1
rc=$?
want=$(grep -c '^kind:' "$broken")
got=$(grep '^FAIL broken:' "$TMP/broken.out" | sed -E 's|^FAIL broken: [^ ]+ [^ ]+ ([^:]+):.*|\1|' | sort -u | wc -l)
if [ "$rc" -ne 0 ] && [ "$got" -eq "$want" ] && ! grep -q '^ok ' "$TMP/broken.out"; then
  pass "validator self-test: all $want broken objects in tests/deploy/broken-manifests.yaml rejected"
else
  cat "$TMP/broken.out"
  fail "validator self-test: exit $rc, rejected $got of $want broken objects"
fi
# What the manifests must say that no schema knows.
for o in "${overlays[@]}"; do
  name="${o%%=*}"
  f="${o#*=}"
  node --input-type=module -e '
    import { readFileSync } from "node:fs";
    import { parse, parseAllDocuments } from "yaml";
    const objs = parseAllDocuments(readFileSync(process.argv[1], "utf8")).map((d) => d.toJS()).filter(Boolean);
    const get = (k, n) => objs.find((o) => o.kind === k && o.metadata.name === n);
    const errs = [];
    const svc = get("Service", "collisiond");
    if (svc?.spec?.clusterIP !== "None") errs.push("collisiond Service is not headless");
    const planner = get("Deployment", "planner")?.spec.template.spec.containers[0];
    const args = (planner?.args || []).join(" ");
    if (!args.includes("--collision=batch")) errs.push("planner does not use --collision=batch");
    if (!args.includes("--collision-target=dns:///collisiond.vrc.svc.cluster.local:50051"))
      errs.push("planner --collision-target is not the headless Service");
    // One pool for every robot: the pods preload no robot and mount no robot files.
    const pod = get("Deployment", "collisiond")?.spec.template.spec;
    if (!(pod?.containers[0].args || []).includes("--robot=none")) errs.push("collisiond does not start with --robot=none");
    if ((pod?.volumes || []).some((v) => v.configMap?.name?.startsWith("vrc-robot")))
      errs.push("collisiond mounts a robot ConfigMap");
    if (!args.includes("--robots=/etc/vrc/robots/robots.yaml")) errs.push("planner has no --robots=/etc/vrc/robots/robots.yaml");
    if (/--(scenario|robot|machinebox)=/.test(args)) errs.push("planner has single-robot flags beside --robots");
    // The list (ConfigMap vrc-robots): every robot has a box, named by the DNS of a rendered
    // Service that selects exactly one machinebox Deployment; each box pinned to its own node,
    // on the host network, on can0, once, behind its own NetworkPolicy.
    const matches = (sel, labels) => sel && Object.entries(sel).every(([k, v]) => labels?.[k] === v);
    const list = objs.find((o) => o.kind === "ConfigMap" && o.metadata.name.startsWith("vrc-robots"));
    const robots = list ? parse(list.data["robots.yaml"]) : [];
    if (!Array.isArray(robots) || robots.length < 2) errs.push("the vrc-robots list names fewer than 2 robots");
    const boxes = objs.filter((o) => o.kind === "Deployment" && o.spec.template.metadata.labels["app.kubernetes.io/name"] === "machinebox");
    if (boxes.length !== (robots || []).length) errs.push(`${boxes.length} machinebox Deployments for ${(robots || []).length} robots`);
    const nodes = new Set();
    for (const r of robots || []) {
      const m = /^([a-z0-9-]+)\.vrc\.svc\.cluster\.local:(\d+)$/.exec(r.machinebox || "");
      if (!m) { errs.push(`robot ${r.name}: machinebox ${r.machinebox} is not SERVICE.vrc.svc.cluster.local:PORT`); continue; }
      const svc = get("Service", m[1]);
      if (!svc) { errs.push(`robot ${r.name}: no Service ${m[1]}`); continue; }
      if (!svc.spec.ports.some((p) => String(p.port) === m[2])) errs.push(`robot ${r.name}: Service ${m[1]} has no port ${m[2]}`);
      const selected = boxes.filter((b) => matches(svc.spec.selector, b.spec.template.metadata.labels));
      if (selected.length !== 1) { errs.push(`robot ${r.name}: Service ${m[1]} selects ${selected.length} boxes`); continue; }
      const d = selected[0], box = d.spec.template.spec;
      if (!box.hostNetwork) errs.push(`${d.metadata.name} is not on the host network`);
      if (!box.nodeSelector || Object.keys(box.nodeSelector).length === 0) errs.push(`${d.metadata.name} has no nodeSelector`);
      nodes.add(JSON.stringify(box.nodeSelector));
      if (!(box.containers[0].args || []).includes("--can=socketcan:can0")) errs.push(`${d.metadata.name} is not on socketcan:can0`);
      if (d.spec.replicas !== 1) errs.push(`${d.metadata.name} replicas is not 1`);
      const labels = d.spec.template.metadata.labels;
      const policies = objs.filter((o) => o.kind === "NetworkPolicy" && matches(o.spec.podSelector.matchLabels, labels));
      if (!policies.some((o) => o.metadata.name === d.metadata.name)) errs.push(`no NetworkPolicy ${d.metadata.name} selecting its pods`);
      for (const o of boxes) if (o !== d && policies.some((p) => matches(p.spec.podSelector.matchLabels, o.spec.template.metadata.labels)))
        errs.push(`the NetworkPolicy of ${d.metadata.name} also selects ${o.metadata.name}`);
    }
    if (nodes.size !== boxes.length) errs.push("two machine boxes share a nodeSelector");
    const hpa = get("HorizontalPodAutoscaler", "collisiond");
    const kinds = (hpa?.spec.metrics || []).map((m) => m.type).sort().join(",");
    if (kinds !== "Pods,Resource") errs.push(`collisiond HPA metrics are ${kinds}, want Pods (custom) and Resource (cpu)`);
    if (!get("PodDisruptionBudget", "collisiond")) errs.push("no collisiond PodDisruptionBudget");
    if (!objs.some((o) => o.kind === "ConfigMap" && o.metadata.name.startsWith("vrc-prometheus-adapter-rules")))
      errs.push("no prometheus-adapter rules ConfigMap");
    if (!objs.some((o) => o.kind === "ServiceMonitor")) errs.push("no ServiceMonitor");
    if (errs.length) { console.log(errs.join("; ")); process.exit(1); }
  ' "$f" >"$TMP/req.out" 2>&1 \
    && pass "overlay $name: headless collisiond --robot=none, planner --robots on dns:/// batch, one pinned host-network box per listed robot behind its Service and policy, HPA cpu+custom, PDB, adapter rules, ServiceMonitor" \
    || fail "overlay $name: $(cat "$TMP/req.out")"
done

# The TLS overlays (those that render cert-manager Certificates): what mutual TLS needs of them.
for o in "${overlays[@]}"; do
  name="${o%%=*}"
  f="${o#*=}"
  grep -q '^kind: Certificate' "$f" || continue
  node --input-type=module -e '
    import { readFileSync } from "node:fs";
    import { parseAllDocuments } from "yaml";
    const objs = parseAllDocuments(readFileSync(process.argv[1], "utf8")).map((d) => d.toJS()).filter(Boolean);
    const certs = objs.filter((o) => o.kind === "Certificate");
    const errs = [];
    for (const id of ["operator", "viewer"])
      if (!certs.some((c) => (c.spec.uris || []).includes(`spiffe://vrc/${id}`))) errs.push(`no certificate for spiffe://vrc/${id}`);
    // Every robot box is a machinebox identity whose certificate names its own Service.
    const boxes = objs.filter((o) => o.kind === "Deployment" && o.spec.template.metadata.labels["app.kubernetes.io/name"] === "machinebox").map((o) => o.metadata.name);
    if (boxes.length < 2) errs.push(`${boxes.length} machine boxes rendered, want one per robot`);
    for (const name of ["collisiond", "planner", ...boxes]) {
      const d = objs.find((o) => o.kind === "Deployment" && o.metadata.name === name);
      const id = boxes.includes(name) ? "machinebox" : name;
      const pod = d.spec.template.spec, c = pod.containers[0], args = c.args || [];
      const flag = (f) => args.find((a) => a.startsWith(`--${f}=`));
      if (args.includes("--plaintext")) errs.push(`${name}: still --plaintext`);
      for (const f of ["tls-cert", "tls-key", "tls-ca", "authz-policy", "health-listen"])
        if (!flag(f)) errs.push(`${name}: no --${f}`);
      const health = Number((flag("health-listen") || "").split(":").pop());
      for (const p of ["startupProbe", "readinessProbe", "livenessProbe"])
        if (c[p]?.grpc?.port !== health) errs.push(`${name}: ${p} is not on the health port ${health}`);
      // The Secret mounted where --tls-cert points must be a Certificate naming this service.
      const dir = (flag("tls-cert") || "").replace(/^--tls-cert=/, "").replace(/\/[^/]*$/, "");
      const mount = (c.volumeMounts || []).find((m) => m.mountPath === dir);
      const vol = (pod.volumes || []).find((v) => v.name === mount?.name);
      const cert = certs.find((x) => x.spec.secretName === vol?.secret?.secretName);
      if (!cert) errs.push(`${name}: no Certificate Secret mounted at ${dir}`);
      else if (!(cert.spec.uris || []).includes(`spiffe://vrc/${id}`)) errs.push(`${name}: mounted certificate is not spiffe://vrc/${id}`);
      else if (!(cert.spec.dnsNames || []).includes(`${name}.vrc.svc.cluster.local`)) errs.push(`${name}: certificate lacks DNS ${name}.vrc.svc.cluster.local`);
    }
    for (const b of boxes) if (!objs.some((o) => o.kind === "NetworkPolicy" && o.metadata.name === b)) errs.push(`${b} NetworkPolicy dropped`);
    if (errs.length) { console.log(errs.join("; ")); process.exit(1); }
  ' "$f" >"$TMP/req.out" 2>&1 \
    && pass "overlay $name: mutual TLS on every service and every robot's box (own certificate each), identities for operator and viewer, probes on the plaintext health port, certificates mounted whole" \
    || fail "overlay $name: $(cat "$TMP/req.out")"
done
cmp -s "$ROOT/deploy/k8s/components/tls/files/authz-policy.yaml" "$ROOT/deploy/security/authz-policy.yaml" \
  && pass "components/tls/files/authz-policy.yaml equals deploy/security/authz-policy.yaml" \
  || fail "deploy/k8s/components/tls/files/authz-policy.yaml differs from deploy/security/authz-policy.yaml (copy it)"

step "kubernetes: ConfigMap copies of the robot and the scene"
files="$ROOT/deploy/k8s/base/files"
cmp -s "$files/scene-pick-place.yaml" "$ROOT/data/scenes/pick-place.yaml" \
  && pass "scene-pick-place.yaml equals data/scenes/pick-place.yaml" \
  || fail "deploy/k8s/base/files/scene-pick-place.yaml differs from data/scenes/pick-place.yaml (copy it)"
cmp -s "$files/scenario-pick-place.yaml" "$ROOT/data/scenarios/pick-place.yaml" \
  && pass "scenario-pick-place.yaml equals data/scenarios/pick-place.yaml" \
  || fail "deploy/k8s/base/files/scenario-pick-place.yaml differs from data/scenarios/pick-place.yaml (copy it)"
robot="${BUILD_DIR:+$BUILD_DIR/share/vrc/robots/powercube6}"
if [ -n "$robot" ] && [ -f "$robot/powercube6.urdf" ]; then
  for f in powercube6.urdf joint_limits.yaml; do
    cmp -s "$files/$f" "$robot/$f" && pass "$f equals the generated $robot/$f" \
      || fail "deploy/k8s/base/files/$f differs from the generated $robot/$f (copy it)"
  done
else
  echo "note robot copy not compared: no generated robot under '${BUILD_DIR:-<no build dir given>}'"
fi

# --- The manifests' arguments on the real binaries ---------------------------------------------
step "smoke: the programs started with the manifests' and the compose file's arguments (loopback)"
bins="${2:-${BUILD_DIR:+$BUILD_DIR/bin}}"
if [ -n "$bins" ] && [ -x "$bins/collisiond" ] && [ -x "$bins/planner" ] && [ -x "$bins/machinebox" ] &&
  [ -x "$bins/hmi" ] && [ -d "$BUILD_DIR/share/vrc/robots" ]; then
  # The stacks start in parallel (each on its own free ports); results in order.
  smokes=()
  for o in "${overlays[@]}"; do
    bash "$ROOT/tests/deploy/smoke-args.sh" k8s "${o#*=}" "$bins" "$BUILD_DIR/share/vrc" >"$TMP/smoke-${o%%=*}.out" 2>&1 &
    smokes+=("$!:overlay ${o%%=*}:$TMP/smoke-${o%%=*}.out")
  done
  bash "$ROOT/tests/deploy/smoke-args.sh" compose "$ROOT/deploy/compose/docker-compose.yml" "$bins" \
    "$BUILD_DIR/share/vrc" >"$TMP/smoke-compose.out" 2>&1 &
  smokes+=("$!:compose:$TMP/smoke-compose.out")
  compose_tls="$TMP/compose-tls.yml"
  docker-compose -f "$ROOT/deploy/compose/docker-compose.yml" -f "$ROOT/deploy/compose/compose.tls.yml" \
    config >"$compose_tls" 2>"$TMP/compose-tls.err" || cp "$TMP/compose-tls.err" "$compose_tls"
  bash "$ROOT/tests/deploy/smoke-args.sh" compose "$compose_tls" "$bins" \
    "$BUILD_DIR/share/vrc" >"$TMP/smoke-compose-tls.out" 2>&1 &
  smokes+=("$!:compose with compose.tls.yml:$TMP/smoke-compose-tls.out")
  for s in "${smokes[@]}"; do
    IFS=: read -r pid what out <<<"$s"
    if wait "$pid"; then
      pass "$what: $(tail -1 "$out" | cut -c1-220)"
    else
      fail "$what, its args on the real binaries: $(cat "$out")"
    fi
  done
else
  echo "note smoke skipped: collisiond, planner, machinebox, hmi not all built in '${bins:-<no build dir given>}'"
fi

# --- Compose ----------------------------------------------------------------------------------
step "compose: docker-compose config"
compose="$ROOT/deploy/compose/docker-compose.yml"
if docker-compose -f "$compose" config -q 2>"$TMP/compose.err"; then
  pass "docker-compose $(docker-compose version --short 2>/dev/null) config -q deploy/compose/docker-compose.yml"
else
  fail "docker-compose config -q: $(cat "$TMP/compose.err")"
fi
if docker-compose -f "$compose" --profile front config >"$TMP/compose-full.yml" 2>"$TMP/compose.err"; then
  pass "docker-compose --profile front config (nginx front)"
  node --input-type=module -e '
    import { readFileSync } from "node:fs";
    import { parse } from "yaml";
    const c = parse(readFileSync(process.argv[1], "utf8"));
    const s = c.services, errs = [];
    const boxes = ["machinebox-arm-left", "machinebox-arm-right"];
    for (const n of ["collisiond", "planner", ...boxes, "prometheus", "grafana", "nginx"])
      if (!s[n]) errs.push(`no service ${n}`);
    if (s.collisiond?.container_name) errs.push("collisiond has container_name: it cannot scale");
    if (s.collisiond?.ports?.length) errs.push("collisiond publishes host ports: it cannot scale");
    const cmd = [].concat(s.planner?.command || []).join(" ");
    if (!cmd.includes("--collision-target=dns:///collisiond:50051")) errs.push("planner is not balanced by DNS over collisiond");
    for (const b of boxes) if (![].concat(s[b]?.command || []).includes("--can=virtual")) errs.push(`${b} is not on the virtual bus`);
    if (![].concat(s.collisiond?.command || []).includes("--robot=none")) errs.push("collisiond does not start with --robot=none");
    if (!cmd.includes("--robots=/etc/vrc/robots/robots.yaml")) errs.push("planner has no --robots list");
    if (!(s.nginx?.profiles || []).includes("front")) errs.push("nginx is not in the front profile");
    if (errs.length) { console.log(errs.join("; ")); process.exit(1); }
  ' "$TMP/compose-full.yml" >"$TMP/req.out" 2>&1 \
    && pass "compose: collisiond --robot=none scalable (no container_name/ports), planner --robots on dns:///collisiond:50051, a box per robot on its virtual bus, nginx in profile front" \
    || fail "compose: $(cat "$TMP/req.out")"
else
  fail "docker-compose --profile front config: $(cat "$TMP/compose.err")"
fi
docker-compose -f "$compose" -f "$ROOT/deploy/compose/compose.tls.yml" config -q 2>"$TMP/compose.err" \
  && pass "docker-compose config -q with deploy/compose/compose.tls.yml (mutual TLS)" \
  || fail "docker-compose config -q with compose.tls.yml: $(cat "$TMP/compose.err")"
live="$ROOT/deploy/compose/live/compose.live.yml"
docker-compose -f "$compose" -f "$live" config -q 2>"$TMP/compose.err" \
  && pass "docker-compose config -q with deploy/compose/live/compose.live.yml (run-live.sh's override)" \
  || fail "docker-compose config -q with the live override: $(cat "$TMP/compose.err")"
# The image (deploy/image/build.sh builds it; too slow for this test): the Containerfile builds
# the four services' binaries and the bundled robot, from a base given as an ARG.
cf="$ROOT/Containerfile"
cf_targets="$(sed -n 's/^ARG VRC_TARGETS="\(.*\)"/\1/p' "$cf")"
cf_miss=""
for t in collisiond planner machinebox hmi vrc_robot_data vrc_data; do
  grep -qw -- "$t" <<<"$cf_targets" || cf_miss="$cf_miss $t"
done
if [ -z "$cf_miss" ] && grep -q '^ARG BASE=' "$cf" && grep -q '^FROM \${BASE}' "$cf" && grep -q '^USER 10001' "$cf"; then
  pass "Containerfile: builds $cf_targets; FROM \${BASE}; USER 10001"
else
  fail "Containerfile: VRC_TARGETS '$cf_targets' lacks${cf_miss:- nothing}, or no ARG BASE / FROM \${BASE} / USER 10001"
fi
nginx="$ROOT/deploy/compose/nginx/nginx.conf"
grep -q 'grpc_pass' "$nginx" && grep -q 'client_max_body_size 0;' "$nginx" \
  && pass "nginx.conf: grpc_pass, client_max_body_size 0" \
  || fail "nginx.conf lacks grpc_pass or client_max_body_size 0"
# Upstreams are variables (re-resolved through compose's DNS), so nginx -t needs no name lookup.
mkdir -p "$TMP/nginx/logs"
nginx -t -q -p "$TMP/nginx" -c "$nginx" -e stderr -g "pid $TMP/nginx/nginx.pid; error_log stderr;" \
  >"$TMP/nginx.out" 2>&1 \
  && pass "nginx -t deploy/compose/nginx/nginx.conf ($(nginx -v 2>&1 | sed 's/.*: //'))" \
  || fail "nginx -t deploy/compose/nginx/nginx.conf: $(cat "$TMP/nginx.out")"

# --- Prometheus -------------------------------------------------------------------------------
step "prometheus: promtool"
prom="$ROOT/deploy/prometheus"
promtool check rules "$prom"/rules/*.yml >"$TMP/p.out" 2>&1 \
  && pass "promtool check rules deploy/prometheus/rules: $(grep -o '[0-9]* rules found' "$TMP/p.out" | tr '\n' ' ')" \
  || fail "promtool check rules: $(cat "$TMP/p.out")"
promtool check config "$prom/prometheus.yml" >"$TMP/p.out" 2>&1 \
  && pass "promtool check config deploy/prometheus/prometheus.yml (compose)" \
  || fail "promtool check config prometheus.yml: $(cat "$TMP/p.out")"
# Debian's Prometheus is built without Kubernetes service discovery, so its promtool cannot parse
# kubernetes_sd_configs: check the rest of that file (relabelings, rules) with the discovery
# replaced by a static target.
sed -e 's|^    kubernetes_sd_configs:|    static_configs:|' -e 's|^      - role: pod|      - targets: ["pod:9151"]|' \
  -e '/^        namespaces:/d' "$prom/prometheus-kubernetes.yml" >"$TMP/prometheus-kubernetes.yml"
cp -r "$prom/rules" "$TMP/rules"
promtool check config "$TMP/prometheus-kubernetes.yml" >"$TMP/p.out" 2>&1 \
  && pass "promtool check config deploy/prometheus/prometheus-kubernetes.yml (kubernetes_sd_configs replaced by a static target: Debian's promtool lacks Kubernetes SD)" \
  || fail "promtool check config prometheus-kubernetes.yml: $(cat "$TMP/p.out")"
(cd "$prom/tests" && promtool test rules vrc-rules-test.yml) >"$TMP/p.out" 2>&1 \
  && pass "promtool test rules deploy/prometheus/tests/vrc-rules-test.yml" \
  || fail "promtool test rules: $(cat "$TMP/p.out")"

# --- Dashboards and queries -------------------------------------------------------------------
step "grafana: dashboards and the metric names every query uses"
cp "$ROOT/deploy/grafana/dashboards/vrc-overview.json" "$TMP/committed.json"
node "$ROOT/deploy/grafana/generate-dashboard.mjs" >/dev/null
if cmp -s "$TMP/committed.json" "$ROOT/deploy/grafana/dashboards/vrc-overview.json"; then
  pass "dashboards/vrc-overview.json is what generate-dashboard.mjs makes"
else
  cp "$TMP/committed.json" "$ROOT/deploy/grafana/dashboards/vrc-overview.json"
  fail "dashboards/vrc-overview.json differs from generate-dashboard.mjs's output (run it)"
fi
# The metric names the services register (tests and the benchmark client excluded).
grep -rhoE --include='*.cc' --exclude='*_test.cc' '"vrc_[a-z0-9_]+"' \
  "$ROOT/cmd/collisiond" "$ROOT/cmd/planner" "$ROOT/cmd/machinebox" "$ROOT/internal/rpc" "$ROOT/internal/metrics" \
  "$ROOT/internal/collision_service" "$ROOT/internal/planner_service" "$ROOT/internal/machinebox_service" \
  "$ROOT/internal/machine" \
  | tr -d '"' | sort -u >"$TMP/metrics.txt"
if [ "$(wc -l <"$TMP/metrics.txt")" -lt 20 ]; then
  fail "found only $(wc -l <"$TMP/metrics.txt") metric names in the code"
fi
node "$TOOLS/check-queries.mjs" "$TMP/metrics.txt" "$TMP/dashboard-rules.yml" \
  "$ROOT"/deploy/grafana/dashboards/*.json "$prom"/rules/*.yml "$ROOT/deploy/k8s/base/files/prometheus-adapter-rules.yaml" \
  >"$TMP/q.out" 2>&1 \
  && pass "$(tail -1 "$TMP/q.out") (against $(wc -l <"$TMP/metrics.txt") metrics in the code)" \
  || { cat "$TMP/q.out"; fail "queries name metrics the services do not export (above)"; }
promtool check rules "$TMP/dashboard-rules.yml" >"$TMP/p.out" 2>&1 \
  && pass "promtool parses every dashboard query ($(grep -c 'record:' "$TMP/dashboard-rules.yml"))" \
  || fail "dashboard queries do not parse: $(cat "$TMP/p.out")"
for f in "$ROOT"/deploy/grafana/provisioning/*/*.yml; do
  node --input-type=module -e 'import {readFileSync} from "node:fs"; import {parse} from "yaml"; const y = parse(readFileSync(process.argv[1], "utf8")); if (y.apiVersion !== 1) process.exit(1);' "$f" 2>/dev/null \
    && pass "grafana provisioning ${f#"$ROOT"/}" || fail "grafana provisioning ${f#"$ROOT"/}: not YAML with apiVersion 1"
done

echo "validate: $((checks - failed)) passed, $failed failed"
[ "$failed" -eq 0 ]
