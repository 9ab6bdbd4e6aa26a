// The sedlab page: sign in, exercises, run form, live progress, result, run history, and the
// timing sweep of the exercises that have one. The parts are modules of their own (api.js, the
// one client of the service; signin.js, exercise.js, progress.js, result.js, history.js,
// sweep.js); this one ties them together.
import * as api from "./api.js";
import { showExercise } from "./exercise.js";
import { fieldSpec, getKey, setKey } from "./fields.js";
import { RunForm, el } from "./form.js";
import { drawOverlay, renderHistory } from "./history.js";
import { cancelFollowed, follow, showProgress } from "./progress.js";
import { showResult, view3d } from "./result.js";
import { showSignIn, signOut } from "./signin.js";
import { $, FINISHED, state, valueText } from "./state.js";
import { SweepPanel } from "./sweep.js";

let sweeps = null;

// ---- parameters: short text -----------------------------------------------------------------

function startValue(spec) {
  const v = getKey(state.exercise.preset, spec.key);
  return v !== undefined ? v : spec.default;
}

function autoLabel(values) {
  const changed = state.form.fields
    .map((f) => f.spec)
    .filter((s) => JSON.stringify(values[s.key]) !== JSON.stringify(startValue(s)))
    .map((s) => `${s.key} = ${valueText(s.key, values[s.key])}`);
  return changed.length ? changed.join(", ") : "the exercise's values";
}

// ---- sign in ---------------------------------------------------------------------------------

async function start() {
  try {
    const who = await api.whoAmI();
    await openLab(who.name);
  } catch (e) {
    if (e.status === 401) showSignIn(openLab);
    else $("load-error").textContent = `The service did not answer: ${e.message}`;
  }
}

async function loadExercises() {
  const sources = (document.querySelector('meta[name="sedlab-exercises"]')?.content || "/api/exercises")
    .split(/\s+/)
    .filter(Boolean);
  let last = null;
  for (const url of sources) {
    try {
      const data = await api.exercisesAt(url);
      return data.exercises || data;
    } catch (e) {
      last = e;
    }
  }
  throw last;
}

async function openLab(name) {
  $("who").textContent = `Signed in as ${name}`;
  $("sign-out").hidden = false;
  $("sign-out").addEventListener("click", signOut, { once: true });
  try {
    const [schema, exercises] = await Promise.all([api.schema(), loadExercises()]);
    state.schema = schema;
    state.exercises = exercises;
  } catch (e) {
    $("load-error").textContent = `The page could not load the engine's parameters or the exercises: ${e.message}`;
    return;
  }
  $("lab").hidden = false;
  $("exercise-list").replaceChildren(
    ...state.exercises.map((ex) => el("li", {}, el("a", { href: `#${ex.id}`, "data-id": ex.id, text: ex.title }))),
  );
  window.addEventListener("hashchange", () => {
    const id = location.hash.slice(1);
    if (state.exercises.some((ex) => ex.id === id)) selectExercise(id, true); // not #main
  });
  selectExercise(location.hash.slice(1), false);
  await refreshHistory();
}

// ---- exercise and form -----------------------------------------------------------------------

function selectExercise(id, focus) {
  const ex = state.exercises.find((e) => e.id === id) || state.exercises[0];
  if (!ex) return;
  state.exercise = ex;
  for (const a of document.querySelectorAll("#exercise-list a")) {
    if (a.dataset.id === ex.id) a.setAttribute("aria-current", "page");
    else a.removeAttribute("aria-current");
  }
  showExercise(ex);

  const missing = [];
  const specs = [];
  for (const f of (ex.fields || []).filter((f) => !f.key.startsWith("sweep."))) {
    const spec = fieldSpec(state.schema, f);
    if (spec) specs.push(spec);
    else missing.push(f.key);
  }
  $("load-error").textContent = missing.length
    ? `This exercise names fields the engine does not have: ${missing.join(", ")}`
    : "";
  state.form = new RunForm($("fields"), specs, ex.preset || {});
  // an exercise of sweeps only (no scene fields) has no run form, and no single runs to show
  const single = specs.length > 0;
  $("run").hidden = !single;
  if (!single) {
    $("result").hidden = true;
    if (!state.follow) $("progress-panel").hidden = true;
  }
  $("run-label").value = "";
  $("form-error").textContent = "";
  renderHistory(openRun);
  drawOverlay();
  sweeps ??= new SweepPanel($);
  sweeps.show(ex);
  if (focus) $("exercise-title").focus();
}

async function submitRun(ev) {
  ev.preventDefault();
  const { values, bad } = state.form.read();
  if (bad.length) {
    $("form-error").textContent = `Not sent: ${bad.length} field(s) refused (${bad.map((f) => f.spec.key).join(", ")}). The reasons are under each field.`;
    bad[0].controls()[0].focus();
    return;
  }
  const scene = structuredClone(state.exercise.preset || {});
  for (const [key, value] of Object.entries(values)) setKey(scene, key, value);
  const label = $("run-label").value.trim() || autoLabel(values);
  $("form-error").textContent = "";
  $("submit").disabled = true;
  try {
    const exercise = state.exercise.id;
    const run = await api.submitRun({ scene, label, exercise });
    follow(run, finished);
    refreshHistory();
  } catch (e) {
    const errors = e.body?.errors || [];
    const elsewhere = state.form.showServerErrors(errors);
    const other = elsewhere.map((x) => `${x.field}: ${x.message}`).join("; ");
    $("form-error").textContent = `The server refused the run: ${e.message}${other ? `. ${other}` : ""}`;
    const first = state.form.fields.find((f) => errors.some((x) => x.field === f.spec.key));
    if (first) first.controls()[0].focus();
  } finally {
    $("submit").disabled = false;
  }
}

// ---- a run: followed while it goes, its result once it ends -------------------------------------

function finished(run) {
  state.run = run;
  showProgress(run);
  $("cancel").disabled = true;
  showResult(run);
  refreshHistory();
}

// A run of the history: a finished one's result, or the progress of one still going.
function openRun(run) {
  if (FINISHED.has(run.status)) {
    showResult(run);
    $("result-title").focus();
  } else follow(run, finished);
}

// ---- run history -----------------------------------------------------------------------------

async function refreshHistory() {
  try {
    // runs a sweep queued (sweep_id set) are shown in its table, not the history
    state.runs = (await api.runs()).filter((r) => !r.sweep_id).reverse();
  } catch {
    return;
  }
  renderHistory(openRun);
}

// ---- wiring ----------------------------------------------------------------------------------

document.addEventListener("DOMContentLoaded", () => {
  $("run-form").addEventListener("submit", submitRun);
  $("reset").addEventListener("click", () => {
    state.form?.reset();
    $("form-error").textContent = "";
  });
  $("cancel").addEventListener("click", cancelFollowed);
  // the 3D view loads three.js and every grain's frames only when it is opened
  $("view3d").addEventListener("toggle", () => {
    if ($("view3d").open && view3d?.shown) view3d.open(view3d.shown);
  });
  start();
});

// For the browser tests and the curious: what the page is doing.
window.sedlab = { state, view3d: () => view3d };
