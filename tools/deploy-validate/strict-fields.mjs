// Unknown-field check for core Kubernetes kinds. The Kubernetes OpenAPI schema allows unknown
// fields (the API server drops them, or refuses them under strict field validation), so a
// misspelt optional field (`imagee`, `readinesProbe`) passes the schema. This walks an object
// along the field types that kubernetes-models declares (its .d.ts files, generated from the same
// OpenAPI spec) and reports every key that its type does not have. Maps (labels, resources) and
// scalars are leaves; kinds not in kubernetes-models (CRDs) are not walked.
import { readFileSync, existsSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const nodeModules = join(dirname(fileURLToPath(import.meta.url)), "node_modules");
const cache = new Map(); // file -> {props: Map<local interface, Map<prop, type>>, imports, aliases}

function parseFile(file) {
  if (cache.has(file)) return cache.get(file);
  const text = readFileSync(file, "utf8");
  const imports = new Map();
  for (const m of text.matchAll(/^import \{ (\w+) \} from "([^"]+)";/gm)) imports.set(m[1], m[2]);
  const aliases = new Map(); // exported alias -> local name
  for (const m of text.matchAll(/^export type \{ (.*) \};/gm)) {
    for (const part of m[1].split(",")) {
      const [local, , alias] = part.trim().split(/\s+/);
      if (alias) aliases.set(alias, local);
    }
  }
  const interfaces = new Map();
  let current = null;
  for (const line of text.split("\n")) {
    const start = line.match(/^export interface (\w+)(?: extends (\w+))? \{/);
    if (start) {
      current = new Map();
      interfaces.set(start[1], current);
      if (start[2] === "TypeMeta") current.set("apiVersion", "string").set("kind", "string");
      continue;
    }
    if (line.startsWith("}")) current = null;
    const prop = current && line.match(/^ {4}"([^"]+)"\??: (.*)$/);
    if (prop) current.set(prop[1], prop[2]);
  }
  const parsed = { imports, aliases, interfaces, file };
  cache.set(file, parsed);
  return parsed;
}

function resolveImport(fromFile, spec) {
  const rel = spec.startsWith(".") ? join(dirname(fromFile), spec) : join(nodeModules, spec);
  const f = rel.replace(/\.js$/, "") + ".d.ts";
  return existsSync(f) ? f : null;
}

// The field map of type `name` as seen from `file`, or null for a leaf.
function fields(file, name) {
  const p = parseFile(file);
  if (p.interfaces.has(name)) return { file, props: p.interfaces.get(name) };
  const spec = p.imports.get(name);
  if (!spec) return null;
  const target = resolveImport(file, spec);
  if (!target) return null;
  const t = parseFile(target);
  const local = t.aliases.get(name) || name;
  return t.interfaces.has(local) ? { file: target, props: t.interfaces.get(local) } : null;
}

function walk(value, type, path, errs) {
  if (!type || value === null || typeof value !== "object") return;
  if (Array.isArray(value)) {
    value.forEach((v, i) => walk(v, type, `${path}[${i}]`, errs));
    return;
  }
  for (const [k, v] of Object.entries(value)) {
    const t = type.props.get(k);
    if (t === undefined) {
      errs.push(`unknown field ${path ? path + "." : ""}${k}`);
      continue;
    }
    const ref = t.match(/^(?:Array<)?(I\w+)>?;$/);
    if (ref) walk(v, fields(type.file, ref[1]), path ? `${path}.${k}` : k, errs);
  }
}

// Errors for obj of `module` (e.g. "kubernetes-models/apps/v1"); null when the kind is not known.
export function unknownFields(module, obj) {
  if (!module.startsWith("kubernetes-models/")) return null;
  const file = join(nodeModules, module, `${obj.kind}.d.ts`);
  if (!existsSync(file)) return null;
  const type = fields(file, `I${obj.kind}`);
  if (!type) return null;
  const errs = [];
  walk(obj, type, "", errs);
  return errs;
}
