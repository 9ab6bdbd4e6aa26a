// Read the model: the engine lines that use a parameter, in a read-only code view. The lines
// come from GET /api/model (computed by the service from engine/src), the text from
// GET /api/model/files/NAME.
import * as api from "./api.js";
import { el } from "./form.js";

const CONTEXT = 2; // lines shown around each range of uses
let model = null;
const files = new Map();

function styles() {
  if (document.querySelector("link[data-code-view]")) return;
  document.head.append(el("link", { rel: "stylesheet", href: "code.css", "data-code-view": "1" }));
}

export async function parameterUses(key) {
  model ??= api.model();
  const m = await model;
  return m.parameters.find((p) => p.key === key) || null;
}

function sourceLines(name) {
  if (!files.has(name)) {
    files.set(name, api.modelFile(name).then((j) => j.lines));
  }
  return files.get(name);
}

function excerpt(lines, used, a, b) {
  const pre = el("pre", { class: "code", tabindex: "0" });
  const lo = Math.max(1, a - CONTEXT);
  const hi = Math.min(lines.length, b + CONTEXT);
  for (let n = lo; n <= hi; n++) {
    const row = el("span", { class: used.has(n) ? "line used" : "line", "data-line": String(n) });
    row.append(el("span", { class: "ln", "aria-hidden": "true", text: String(n).padStart(4) }));
    row.append(document.createTextNode(` ${lines[n - 1]}\n`));
    pre.append(row);
  }
  return pre;
}

// Every range of lines that uses `key`, each with a little context, the used lines marked.
export async function codeView(key) {
  styles();
  const p = await parameterUses(key);
  const box = el("div", { class: "code-view", role: "region", "aria-label": `engine lines that use ${key}` });
  if (!p) {
    box.append(el("p", { text: `${key} is not in the engine's parameter table.` }));
    return box;
  }
  const fills = p.field ? `the Scene field ${p.field}` : "a value the scene loader reads by hand";
  box.append(
    el("p", {
      class: "code-intro",
      text: `${key} is set in the parameter table, engine/src/${p.row.file} line ${p.row.line}, and fills ${fills}. The engine reads it here (marked lines):`,
    }),
  );
  for (const use of p.uses) {
    const lines = await sourceLines(use.file);
    const used = new Set(use.lines);
    for (const [a, b] of use.ranges) {
      box.append(el("h4", { text: `engine/src/${use.file}, line${b > a ? `s ${a} to ${b}` : ` ${a}`}` }));
      box.append(excerpt(lines, used, a, b));
    }
  }
  return box;
}

// A field's "where the engine uses it": the code view opens under it on demand.
export function modelLink(key) {
  const details = el("details", { class: "model-link" }, el("summary", { text: "Where the engine uses it" }));
  details.addEventListener("toggle", async () => {
    if (!details.open || details.dataset.loaded) return;
    details.dataset.loaded = "1";
    try {
      details.append(await codeView(key));
    } catch (e) {
      details.append(el("p", { class: "error", role: "alert", text: `The engine's source could not be loaded: ${e.message}` }));
    }
  });
  return details;
}
