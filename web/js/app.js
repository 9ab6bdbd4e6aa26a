// The sedlab page: sign in, exercises, run form, live progress, result, run history, and the
// timing sweep of the exercises that have one (sweep.js).
import { formatG, short } from "./format.js";
import { fieldSpec, getKey, setKey, valueWords } from "./fields.js";
import { RunForm, el } from "./form.js";
import { figureLinks, grainColours, linePlot, savableFigure } from "./plot.js";
import { Preview } from "./preview.js";
import { SweepPanel } from "./sweep.js";
import { View3D } from "./view3d.js";

const $ = (id) => document.getElementById(id);
const POLL_MS = 700;
const SWEEP_RUN = /^sweep [0-9a-f]{8}: /; // runs a sweep queued: shown in its table, not the history
const FINISHED = new Set(["succeeded", "failed", "cancelled", "timed_out", "lost"]);
const STATUS_WORDS = {
  queued: "waiting for a free core",
  running: "running",
  succeeded: "finished",
  failed: "failed",
  cancelled: "cancelled",
  timed_out: "stopped at its time limit",
  lost: "lost when the service restarted",
};
const STATUS_SENTENCES = {
  queued: "The run is waiting for a free core.",
  running: "The run is running.",
  succeeded: "The run finished.",
  failed: "The run failed.",
  cancelled: "The run was cancelled.",
  timed_out: "The run was stopped at its time limit.",
  lost: "The run was lost when the service restarted.",
};
const DOWNLOAD_WORDS = {
  "vtk.zip": "VTK series for ParaView (.pvd and one .vtp per frame)",
  "csv.zip": "CSV series for ParaView (trajectory.K.csv, one per frame)",
  "particles.h5": "HDF5 file written by the engine (all frames)",
  "timing.json": "timing of the run (JSON)",
  "timing.csv": "timing of the run (CSV, one row per rank)",
};

const state = {
  schema: null,
  exercises: [],
  exercise: null,
  form: null,
  run: null, // the run being followed or shown
  follow: null, // {stop()} of the event stream or the poller
  runs: [],
  overlay: new Set(),
  trajectories: new Map(),
};

class ApiError extends Error {
  constructor(status, body) {
    super(body?.detail || `HTTP ${status}`);
    this.status = status;
    this.body = body || {};
  }
}

// The CSRF value the service set beside the session cookie; every change sends it back.
function csrfToken() {
  const m = document.cookie.match(/(?:^|;\s*)sedlab_csrf=([^;]*)/);
  return m ? decodeURIComponent(m[1]) : "";
}

async function api(path, options = {}) {
  const init = { credentials: "same-origin", ...options };
  const headers = { ...(options.headers || {}) };
  if ((init.method || "GET").toUpperCase() !== "GET") headers["X-CSRF-Token"] = csrfToken();
  if (init.body !== undefined) {
    headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(init.body);
  }
  init.headers = headers;
  const r = await fetch(path, init);
  let body = null;
  try {
    body = await r.json();
  } catch {
    body = null;
  }
  if (!r.ok) throw new ApiError(r.status, body);
  return body;
}

// ---- parameters: units and short text -------------------------------------------------------

function unitOf(key) {
  const [section, name] = key.split(".");
  return state.schema?.properties?.[section]?.properties?.[name]?.["x-unit"] || "";
}

function valueText(key, value) {
  return valueWords(value, unitOf(key), short);
}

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
    const who = await api("/api/session");
    await openLab(who.name);
  } catch (e) {
    if (e.status === 401) showSignIn();
    else $("load-error").textContent = `The service did not answer: ${e.message}`;
  }
}

function showSignIn() {
  const asked = new URLSearchParams(location.search);
  if (asked.get("course")) $("signin-course").value = asked.get("course");
  if (asked.get("login")) $("signin-login").value = asked.get("login");
  $("signin").hidden = false;
  (asked.get("login") ? $("signin-password") : $("signin-login")).focus();
  $("signin-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const course = $("signin-course").value.trim();
    const login = $("signin-login").value.trim();
    const password = $("signin-password").value;
    const code = $("signin-code").value.trim();
    try {
      const s = code
        ? await api("/api/session/code", { method: "POST", body: { course, login, code, password } })
        : await api("/api/session", { method: "POST", body: { course, login, password } });
      $("signin-password").value = $("signin-code").value = "";
      $("signin").hidden = true;
      await openLab(s.name);
    } catch (e) {
      const first = e.body?.errors?.[0];
      $("signin-error").textContent = first ? `${first.field}: ${first.message}` : e.message;
    }
  });
}

async function signOut() {
  try {
    await api("/api/session", { method: "DELETE" });
  } finally {
    location.assign("/");
  }
}

async function loadExercises() {
  const sources = (document.querySelector('meta[name="sedlab-exercises"]')?.content || "/api/exercises")
    .split(/\s+/)
    .filter(Boolean);
  let last = null;
  for (const url of sources) {
    try {
      const data = await api(url);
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
    const [schema, exercises] = await Promise.all([api("/api/schema"), loadExercises()]);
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
  $("exercise").hidden = false;
  $("exercise-title").textContent = ex.title;
  $("exercise-text").replaceChildren(...(ex.text || []).map((p) => el("p", {}, ...withCode(p))));
  $("exercise-handin").replaceChildren(...(ex.hand_in || []).map((p) => el("li", { text: p })));
  document.querySelector(".report-link a").href = `report.html?exercise=${encodeURIComponent(ex.id)}`;
  $("exercise-rubric").replaceChildren(rubricTable(ex.rubric || [], ex.grading));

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
  renderHistory();
  drawOverlay();
  sweeps ??= new SweepPanel(api, $);
  sweeps.show(ex);
  if (focus) $("exercise-title").focus();
}

// `text` with its `backticked` parts as <code>, as the exercise files write commands and keys.
function withCode(text) {
  return text.split(/`([^`]+)`/).map((part, i) => (i % 2 ? el("code", { text: part }) : part));
}

function rubricTable(rubric, grading) {
  if (!rubric.length) {
    const checks = grading?.checks || [];
    if (!checks.length) return el("p", { text: "This exercise is not graded." });
    return el(
      "div",
      {},
      el("p", { text: "Not scored in points; the instructor checks that:" }),
      el("ul", {}, ...checks.map((c) => el("li", { text: c }))),
    );
  }
  const rows = rubric.map((r) =>
    el(
      "tr",
      {},
      el("th", { scope: "row", text: r.criterion }),
      el("td", { text: `${r.points[1]} points: ${r.excellent}` }),
      el("td", { text: `${r.points[0]} point${r.points[0] === 1 ? "" : "s"}: ${r.poor}` }),
    ),
  );
  const head = el(
    "tr",
    {},
    el("th", { scope: "col", text: "Criterion" }),
    el("th", { scope: "col", text: "An excellent answer" }),
    el("th", { scope: "col", text: "A poor answer" }),
  );
  const total = rubric.reduce((sum, r) => sum + r.points[1], 0);
  return el(
    "div",
    { class: "table-wrap" },
    el(
      "table",
      { class: "rubric" },
      el("caption", { text: `Each criterion scores 1 to 5 points; ${total} points in all.` }),
      el("thead", {}, head),
      el("tbody", {}, ...rows),
    ),
  );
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
    const run = await api("/api/runs", { method: "POST", body: { scene, label, exercise } });
    follow(run);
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

// ---- progress --------------------------------------------------------------------------------

function stopFollowing() {
  state.follow?.stop();
  state.follow = null;
}

function follow(run) {
  stopFollowing();
  state.run = run;
  $("progress-panel").hidden = false;
  $("progress-run").textContent = `"${run.label}"`;
  $("cancel").disabled = false;
  showProgress(run);
  let ended = false;
  const end = (finalRun) => {
    if (ended) return;
    ended = true;
    stopFollowing();
    finished(finalRun);
  };
  const poll = () => {
    const timer = setInterval(async () => {
      try {
        const now = await api(run.links.self);
        showProgress(now);
        if (FINISHED.has(now.status)) end(now);
      } catch (e) {
        $("progress-status").textContent = `Lost touch with the service (${e.message}); trying again.`;
      }
    }, POLL_MS);
    state.follow = { stop: () => clearInterval(timer), kind: "polling" };
  };
  if (!("EventSource" in window) || window.SEDLAB_NO_SSE) {
    poll();
    return;
  }
  const events = new EventSource(run.links.events);
  events.addEventListener("progress", (e) => showProgress(JSON.parse(e.data)));
  events.addEventListener("status", (e) => end(JSON.parse(e.data)));
  events.onerror = () => {
    events.close();
    if (!ended) poll(); // the stream broke: ask every so often instead
  };
  state.follow = { stop: () => events.close(), kind: "events" };
}

// Time left from the pace seen since the run was first seen running (this browser's clock).
function timeLeft(p) {
  if (p.status !== "running" || !(p.progress > 0)) return "";
  const now = performance.now() / 1000;
  const seen = (state.pace ??= { id: state.run?.id, t: now, progress: p.progress });
  if (seen.id !== state.run?.id) {
    state.pace = null;
    return timeLeft(p);
  }
  const rate = (p.progress - seen.progress) / (now - seen.t);
  if (!(now - seen.t > 1 && rate > 0)) return "";
  const left = (1 - p.progress) / rate;
  return left < 60 ? `about ${Math.ceil(left)} s left` : `about ${Math.ceil(left / 60)} min left`;
}

function showProgress(p) {
  const bar = $("progress");
  bar.value = p.progress;
  const left = timeLeft(p);
  bar.setAttribute("aria-valuetext", `${Math.round(p.progress * 100)} percent${left ? `, ${left}` : ""}`);
  const steps = p.steps ? `step ${p.step} of ${p.steps}, simulated time ${short(p.sim_time)} s` : "";
  $("progress-text").textContent =
    `${Math.round(p.progress * 100)} %${steps ? `: ${steps}` : ""}${left ? `; ${left}` : ""}`;
  const status = $("progress-status");
  const text = (p.status === "running" && queueWords(p.scheduler)) || STATUS_SENTENCES[p.status] || `The run is ${p.status}.`;
  if (status.dataset.text !== text) {
    status.dataset.status = p.status;
    status.dataset.text = text;
    status.textContent = text;
  }
}

// A batch job waiting in the cluster's queue: its place and the scheduler's start estimate.
function queueWords(s) {
  if (!s || s.state !== "PENDING") return "";
  const place = s.position ? `, number ${s.position} in its queue` : "";
  const when = s.start_estimate
    ? `; Slurm expects it to start at ${new Date(s.start_estimate * 1000).toLocaleTimeString()}`
    : "";
  const why = s.reason ? ` (waiting for: ${s.reason})` : "";
  return `The run waits in the cluster's queue: Slurm job ${s.job_id}${place}${when}${why}.`;
}

async function cancelRun() {
  if (!state.run) return;
  $("cancel").disabled = true;
  $("progress-status").textContent = "Cancelling...";
  try {
    await api(state.run.links.cancel, { method: "DELETE" });
  } catch (e) {
    $("progress-status").textContent = `Could not cancel: ${e.message}`;
  }
}

function finished(run) {
  state.run = run;
  showProgress(run);
  $("cancel").disabled = true;
  showResult(run);
  refreshHistory();
}

// ---- result ----------------------------------------------------------------------------------

async function trajectoryOf(run) {
  if (!state.trajectories.has(run.id)) {
    state.trajectories.set(run.id, await api(`/api/runs/${run.id}/trajectory`));
  }
  return state.trajectories.get(run.id);
}

function sceneCaption(run, data) {
  const s = run.scene || {};
  const span = data.time.length ? `t = 0 to ${short(data.time.at(-1))} s` : "no frames";
  const shown = data.ids.length < data.grains ? `${data.ids.length} of ${data.grains}` : `${data.grains}`;
  return (
    `Run "${run.label}": ${shown} grain(s), d = ${valueText("particles.diameter", s.particles?.diameter)}, ` +
    `rho_s = ${valueText("particles.density", s.particles?.density)}, ` +
    `${flowWords(s)}; ${spinWords(s)}` +
    `${s.time?.integrator} integrator, dt = ${valueText("time.dt", s.time?.dt)}; ${span}, ` +
    `${data.frames} frames stored.`
  );
}

// The flow in a caption, by the numbers its profile uses.
function flowWords(s) {
  const f = s.fluid || {};
  const U = valueText("fluid.velocity", f.velocity);
  switch (f.profile) {
    case "still":
      return "still water";
    case "uniform":
      return `uniform flow U = ${U}`;
    case "linear":
      return `linear profile, U = ${U} at H = ${valueText("fluid.depth", f.depth)}`;
    case "power":
      return `power profile, U = ${U} at H = ${valueText("fluid.depth", f.depth)}, p = ${short(f.power_exponent)}`;
    case "table":
      return `table profile of ${Array.isArray(f.table) ? f.table.length : "its"} samples`;
    default:
      return `log profile, u* = ${valueText("fluid.shear_velocity", f.shear_velocity)}`;
  }
}

function spinWords(s) {
  if (!s.forces?.magnus) return "";
  const c = s.forces.magnus_coefficient ?? 1;
  return `Magnus force on (C = ${short(c)}), spin ${valueText("initial.spin", s.initial?.spin ?? [0, 0, 0])}; `;
}

const plotFigure = (svg, filename) => savableFigure(svg, filename);
const download = (href, text) => el("a", { href, download: "", text });

function resultPlots(run, data) {
  const colourBy = grainColours(data);
  const caption = `${sceneCaption(run, data)}${colourBy ? ` Each line is a grain, coloured by its ${colourBy.label.replace(/ \(.*/, "")}.` : ""}`;
  const grains = data.ids.map((id, g) => ({ id, g }));
  const label = (id) => (grains.length > 1 && !colourBy ? `grain ${id}` : "");
  const series = (fx, fy) =>
    grains.map(({ id, g }) => ({
      label: label(id),
      x: data.time.map((_, k) => fx(k, g)),
      y: data.time.map((_, k) => fy(k, g)),
    }));
  const pos = data.position;
  const vel = data.velocity;
  const name = run.id.slice(0, 8);
  return [
    plotFigure(
      linePlot({
        title: "Grain trajectory in the x-z plane",
        xlabel: "streamwise distance x (m)",
        ylabel: "height above the bed z (m)",
        series: series((k, g) => pos[k][g][0], (k, g) => pos[k][g][2]),
        caption: `${caption} The axes are not drawn to the same scale.`,
        yFromZero: true,
        colourBy,
      }),
      `${name}-trajectory.svg`,
    ),
    plotFigure(
      linePlot({
        title: "Height above the bed against time",
        xlabel: "time t (s)",
        ylabel: "height z (m)",
        series: series((k) => data.time[k], (k, g) => pos[k][g][2]),
        caption,
        yFromZero: true,
        colourBy,
      }),
      `${name}-height.svg`,
    ),
    plotFigure(
      linePlot({
        title: "Grain speed against time",
        xlabel: "time t (s)",
        ylabel: "speed |v| (m/s)",
        series: series((k) => data.time[k], (k, g) => Math.hypot(...vel[k][g])),
        caption,
        yFromZero: true,
        colourBy,
      }),
      `${name}-speed.svg`,
    ),
  ];
}

let preview = null;
let sweeps = null;
let view3d = null;

async function showResult(run) {
  state.run = run;
  $("result").hidden = false;
  $("result-title").textContent = `Result of "${run.label}"`;
  const box = $("result-message");
  box.className = `message ${run.status}`;
  box.setAttribute("role", run.status === "succeeded" ? "status" : "alert");
  const warnings = run.timing?.warnings || [];
  const head =
    run.status === "succeeded"
      ? warnings.length
        ? `The run finished, with ${warnings.length === 1 ? "a warning" : "warnings"} from the engine:`
        : "The run finished."
      : run.status === "failed"
        ? "The run failed. The engine says:"
        : `The run was ${STATUS_WORDS[run.status] || run.status}:`;
  const words = run.message && run.message !== "done" ? run.message : "";
  box.replaceChildren(
    el("p", { text: head }),
    words ? el("pre", { text: words }) : "",
    run.status === "succeeded" && warnings.length
      ? el("ul", { class: "warnings" }, ...warnings.map((w) => el("li", { text: w })))
      : "",
  );
  offerFixes(run);

  const body = $("result-body");
  let data = null;
  try {
    data = await trajectoryOf(run);
  } catch (e) {
    data = null;
    body.hidden = true;
    box.append(el("p", { text: `No frames to show: ${e.message}.` }));
    return;
  }
  if (state.run?.id !== run.id) return; // another run was opened meanwhile
  body.hidden = false;
  $("plots").replaceChildren(...(data.time.length ? resultPlots(run, data) : []));
  preview ??= new Preview($("preview"), $("preview-play"), $("preview-frame"), $("preview-time"));
  if (data.time.length) preview.setData(data);
  view3d ??= new View3D($("view3d"));
  view3d.shown = run;
  if ($("view3d").open) view3d.open(run, api);
  const t = run.timing;
  $("timing").textContent = t
    ? `${t.steps} steps of ${t.particles} grain(s) on ${t.ranks} rank(s) (${t.mode}) took ` +
      `${short(t.wall_seconds)} s of wall time: ${short(t.ns_per_particle_step ?? 1e9 / t.particle_steps_per_second)} ns per grain and step.`
    : "No timing was written for this run.";
  $("downloads").replaceChildren(...downloadItems(run));
}

function downloadItems(run) {
  const files = run.links.files;
  const items = Object.entries(DOWNLOAD_WORDS)
    .filter(([name]) => files[name])
    .map(([name, words]) =>
      el("li", {}, el("a", { href: files[name], download: "", text: name }), ` ${words}`),
    );
  const figures = figureLinks(files, "Figures: ", download);
  return figures ? [...items, figures] : items;
}

// A value rounded down to two significant digits, as the engine quotes a stable step.
function floor2(x) {
  const unit = 10 ** (Math.floor(Math.log10(x)) - 1);
  return Number((Math.floor(x / unit) * unit).toPrecision(2));
}

// After a blow-up, or a run whose step the engine calls inaccurate: stable against accurate in
// words, and buttons that put the stable step, the accurate step or the exponential integrator
// into the form.
function offerFixes(run) {
  const fix = $("result-fix");
  fix.hidden = true;
  const stable = /time\.dt <= ([0-9.eE+-]+) s/.exec(run.message || "")?.[1];
  const st = run.timing?.stability;
  const inaccurate = run.status === "succeeded" && st && st.predicted_error_hops > 0.01;
  if (!stable && !inaccurate) return;
  const dtField = state.form?.field("time.dt");
  const integrator = state.form?.field("time.integrator");
  const accurate = st?.accurate_dt_seconds > 0 ? floor2(st.accurate_dt_seconds) : null;
  const tau = st?.tau_seconds ? `${short(st.tau_seconds * 1000)} ms` : "the grain's response time";
  const name = run.scene?.time?.integrator;
  const words = [
    stable
      ? `A step below the integrator's stability limit keeps the run from blowing up, but stable is not accurate: ` +
        `near the limit the path zig-zags (a sawtooth) where the accurate run is smooth.`
      : `This step is stable, but not accurate: the path can zig-zag where the accurate run is smooth.`,
    accurate
      ? `With ${name}, the engine's work-precision data put the error under 1 % of a hop's height at ` +
        `time.dt <= ${formatG(accurate)} s (the grain's response time is tau = ${tau}).`
      : "",
    name !== "exponential"
      ? "The exponential integrator solves the drag's relaxation exactly over each step: it is stable at any dt and accurate at a far larger one."
      : "",
  ].filter(Boolean);
  const buttons = [];
  const put = (text, action) => {
    const b = el("button", { type: "button", class: "secondary", text });
    b.addEventListener("click", action);
    buttons.push(b);
  };
  const setDt = (dt) => () => {
    dtField.set(dt);
    dtField.controls()[0].focus();
  };
  if (dtField && stable) put(`Put time.dt = ${stable} s into the form`, setDt(Number(stable)));
  if (dtField && accurate) {
    put(`Put the accurate time.dt = ${formatG(accurate)} s into the form`, setDt(accurate));
  }
  if (integrator?.spec.choices.includes("exponential") && name !== "exponential") {
    put("Use the exponential integrator", () => {
      integrator.set("exponential");
      integrator.controls()[0].focus();
    });
  }
  fix.replaceChildren(...words.map((w) => el("p", { text: w })), el("div", { class: "buttons" }, ...buttons));
  fix.hidden = false;
}

// ---- run history and overlay -----------------------------------------------------------------

async function refreshHistory() {
  try {
    state.runs = (await api("/api/runs")).filter((r) => !SWEEP_RUN.test(r.label)).reverse();
  } catch {
    return;
  }
  renderHistory();
}

// The runs of the exercise on show: each exercise keeps its own history.
function exerciseRuns() {
  return state.runs.filter((r) => r.exercise === state.exercise?.id);
}

function renderHistory() {
  if (!state.exercise) return;
  const runs = exerciseRuns();
  $("history").hidden = runs.length === 0 || $("run").hidden;
  const keys = (state.exercise.fields || []).map((f) => f.key);
  const rows = runs.map((run) => {
    const box = el("input", {
      type: "checkbox",
      id: `overlay-${run.id}`,
      checked: state.overlay.has(run.id),
      disabled: !FINISHED.has(run.status),
      "aria-label": `Overlay run "${run.label}"`,
    });
    box.addEventListener("change", () => {
      if (box.checked) state.overlay.add(run.id);
      else state.overlay.delete(run.id);
      drawOverlay();
    });
    const open = el("button", { type: "button", class: "secondary small", text: "Show" });
    open.setAttribute("aria-label", `Show run "${run.label}"`);
    open.addEventListener("click", () => {
      if (FINISHED.has(run.status)) {
        showResult(run);
        $("result-title").focus();
      } else follow(run);
    });
    const values = keys
      .filter((k) => getKey(run.scene, k) !== undefined)
      .map((k) => `${k.split(".")[1]} ${valueText(k, getKey(run.scene, k))}`)
      .join("; ");
    return el(
      "tr",
      { "data-run": run.id },
      el("td", {}, box),
      el("td", { text: run.label }),
      el("td", { text: STATUS_WORDS[run.status] || run.status }),
      el("td", { class: "values", text: values }),
      el("td", { text: new Date(run.created * 1000).toLocaleTimeString() }),
      el("td", {}, open),
    );
  });
  $("history-table").tBodies[0].replaceChildren(...rows);
}

async function drawOverlay() {
  let runs = exerciseRuns().filter((r) => state.overlay.has(r.id));
  const target = $("overlay");
  if (runs.length === 0) {
    target.replaceChildren();
    return;
  }
  let data;
  try {
    data = await Promise.all(runs.map(trajectoryOf));
  } catch (e) {
    target.replaceChildren(el("p", { class: "error", text: `Could not load a run's frames: ${e.message}` }));
    return;
  }
  const keys = (state.exercise.fields || []).map((f) => f.key);
  const varied = keys.filter((k) => new Set(runs.map((r) => JSON.stringify(getKey(r.scene, k)))).size > 1);
  const fixed = keys.filter((k) => !varied.includes(k));
  if (varied.length === 1 && runs.every((r) => typeof getKey(r.scene, varied[0]) === "number")) {
    const order = runs.map((r, i) => [getKey(r.scene, varied[0]), i]).sort((a, b) => a[0] - b[0]);
    runs = order.map(([, i]) => runs[i]); // in the order of the varied value
    data = order.map(([, i]) => data[i]);
  }
  const series = runs.map((run, i) => ({
    label: varied.length ? varied.map((k) => `${k} = ${valueText(k, getKey(run.scene, k))}`).join(", ") : run.label,
    x: data[i].position.map((f) => f[0][0]),
    y: data[i].position.map((f) => f[0][2]),
  }));
  const title = varied.length === 1 ? `Trajectories as ${varied[0]} varies` : `Trajectories of ${runs.length} runs`;
  const held = fixed.map((k) => `${k} = ${valueText(k, getKey(runs[0].scene, k))}`).join("; ");
  const warn = varied.length > 1 ? " More than one parameter differs between these runs." : "";
  const caption =
    `First grain of each run, ${runs.length} run(s). Held fixed: ${held || "nothing"}.${warn} ` +
    "The axes are not drawn to the same scale.";
  const svg = linePlot({
    title,
    xlabel: "streamwise distance x (m)",
    ylabel: "height above the bed z (m)",
    series,
    caption,
    yFromZero: true,
  });
  target.replaceChildren(plotFigure(svg, "overlay-trajectories.svg"));
}

// ---- wiring ----------------------------------------------------------------------------------

document.addEventListener("DOMContentLoaded", () => {
  $("run-form").addEventListener("submit", submitRun);
  $("reset").addEventListener("click", () => {
    state.form?.reset();
    $("form-error").textContent = "";
  });
  $("cancel").addEventListener("click", cancelRun);
  // the 3D view loads three.js and every grain's frames only when it is opened
  $("view3d").addEventListener("toggle", () => {
    if ($("view3d").open && view3d?.shown) view3d.open(view3d.shown, api);
  });
  start();
});

// For the browser tests and the curious: what the page is doing.
window.sedlab = { state, view3d: () => view3d };
