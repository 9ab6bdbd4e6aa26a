// The report builder (students) and the class grading view (instructor). No build step.
import { request, useBearer } from "./js/api.js";

const $ = (sel) => document.querySelector(sel);
let EXERCISE = new URLSearchParams(location.search).get("exercise") || "single-grain-study";
const TOKEN_KEY = "sedlab_instructor";
const MIN_WORDS = 20; // the grader's shortest text it counts as an explanation
let token = sessionStorage.getItem(TOKEN_KEY) || "";
let me = null;
let runs = [];
let hand = null; // the exercise's hand-in: its texts, open fields, runs or sweeps (GET /api/reports/evidence)
const series = [];

const api = request; // the one client (js/api.js), answering fetch's Response
useBearer(token);

function postJSON(path, body) {
  return api(path, { method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body) });
}

// The service's reason for a refusal, in words (its JSON "detail" and field errors).
async function reason(r) {
  let text = `${r.status} ${r.statusText}`;
  try {
    const data = await r.json();
    if (data.detail) text = typeof data.detail === "string" ? data.detail : JSON.stringify(data.detail);
    if (Array.isArray(data.errors) && data.errors.length) {
      text += ": " + data.errors.map((e) => `${e.field}: ${e.message}`).join("; ");
    }
  } catch { /* not JSON: the status line says it */ }
  return text;
}

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === true) node.setAttribute(k, "");
    else if (v !== false && v !== null && v !== undefined) node.setAttribute(k, v);
  }
  for (const c of children) if (c !== null && c !== undefined) node.append(c);
  return node;
}

function say(where, text) { $(where).textContent = text; }

// Busy buttons cannot be pressed twice; the status line says what is going on.
async function busy(button, work) {
  button.disabled = true;
  try { return await work(); } finally { button.disabled = false; }
}

function download(blob, name) {
  const url = URL.createObjectURL(blob);
  const a = el("a", { href: url, download: name, hidden: true });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

function fileName(r, fallback) {
  const m = /filename="?([^";]+)"?/.exec(r.headers.get("Content-Disposition") || "");
  return m ? m[1] : fallback;
}

// ---- what differs between runs, in the exercise's words ----------------------------------------

const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

// The exercise's open fields whose values are not the same in all these runs.
function differing(list) {
  return (hand?.fields || []).filter((f) => list.some((r) => !same(r.values[f.key], list[0].values[f.key])));
}

function number(v) { return typeof v === "number" ? String(Number(v.toPrecision(6))) : v; }

function valueText(f, v) {
  if (v === null || v === undefined) return "default";
  const text = Array.isArray(v) ? `(${v.map(number).join(", ")})`
    : typeof v === "object" ? Object.entries(v).map(([k, x]) => `${k} ${number(x)}`).join(", ")
      : String(number(v));
  return f.unit ? `${text} ${f.unit}` : text;
}

const lower = (label) => label.charAt(0).toLowerCase() + label.slice(1);

// ---- the overlay figure ----------------------------------------------------------------------

const SVG = "http://www.w3.org/2000/svg";
function svgEl(tag, attrs = {}, text = "") {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text) node.textContent = text;
  return node;
}

const tick = (v) => (v === 0 ? "0" : String(Number(v.toPrecision(2))));

// One overlay figure: grain paths z against x, titled, axes labelled with units, a legend.
function overlay(fig, lines) {
  const W = 600, H = 360, L = 84, R = 20, T = 36, B = 52;
  const xs = lines.flatMap((l) => l.x), ys = lines.flatMap((l) => l.y);
  const [x0, x1] = [Math.min(0, ...xs), Math.max(...xs, 1e-9)];
  const [y0, y1] = [0, Math.max(...ys, 1e-9)];
  const px = (x) => L + ((x - x0) / (x1 - x0)) * (W - L - R);
  const py = (y) => H - B - ((y - y0) / (y1 - y0)) * (H - T - B);
  const svg = svgEl("svg", { viewBox: `0 0 ${W} ${H}`, width: W, height: H, role: "img",
    "aria-label": `${fig.title}: ${fig.y.label} (${fig.y.unit}) against ${fig.x.label} (${fig.x.unit})` });
  svg.append(svgEl("title", {}, fig.title));
  svg.append(svgEl("text", { x: W / 2, y: 22, "text-anchor": "middle", class: "title",
    "font-weight": "bold" }, fig.title));
  svg.append(svgEl("text", { x: (L + W - R) / 2, y: H - 12, "text-anchor": "middle", class: "xlabel" },
    `${fig.x.label} (${fig.x.unit})`));
  const mid = (T + H - B) / 2;
  svg.append(svgEl("text", { x: 18, y: mid, transform: `rotate(-90 18 ${mid})`,
    "text-anchor": "middle", class: "ylabel" }, `${fig.y.label} (${fig.y.unit})`));
  svg.append(svgEl("rect", { x: L, y: T, width: W - L - R, height: H - T - B, fill: "none", stroke: "#888" }));
  for (const [v, pos] of [[x0, "start"], [x1, "end"]]) {
    svg.append(svgEl("text", { x: px(v), y: H - B + 16, "text-anchor": pos, class: "tick" }, tick(v)));
  }
  for (const v of [y0, y1]) {
    svg.append(svgEl("text", { x: L - 6, y: py(v) + 4, "text-anchor": "end", class: "tick" }, tick(v)));
  }
  const colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];
  lines.forEach((l, i) => {
    const d = l.x.map((x, k) => `${k ? "L" : "M"}${px(x).toFixed(1)},${py(l.y[k]).toFixed(1)}`).join("");
    svg.append(svgEl("path", { d, fill: "none", stroke: colors[i % colors.length], "stroke-width": 1.5 }));
    svg.append(svgEl("text", { x: W - R - 6, y: T + 16 + 15 * i, "text-anchor": "end",
      fill: colors[i % colors.length], class: "legend" }, l.label));
  });
  return svg;
}

// ---- who is asking ---------------------------------------------------------------------------

async function whoami() {
  say("#who-error", "");
  let r;
  try {
    r = await api("/api/session");
  } catch (e) {
    say("#who-line", "");
    say("#who-error", `The lab does not answer (${e.message}); reload the page when it is back.`);
    return null;
  }
  if (r.status === 401 && token) {
    forgetToken();
    const who = await whoami();
    say("#who-error", "That instructor token was not accepted; check it and try again.");
    $("#teacher-box").open = true;
    $("#teacher-token").focus();
    return who;
  }
  if (r.status === 401) {
    say("#who-line", "You have no session yet: sign in with your login and password.");
    $("#login").hidden = false;
    return null;
  }
  if (!r.ok) {
    say("#who-error", `Could not check your session: ${await reason(r)}`);
    return null;
  }
  const who = await r.json();
  say("#who-line", who.instructor ? "Signed in as the instructor." : `Signed in as ${who.name}.`);
  $("#login").hidden = true;
  $("#teacher-box").hidden = who.instructor;
  $("#sign-out").hidden = !who.instructor;
  return who;
}

function forgetToken() {
  token = "";
  useBearer(token);
  sessionStorage.removeItem(TOKEN_KEY);
}

// ---- the builder -----------------------------------------------------------------------------

const ticked = () => [...document.querySelectorAll("#runs input:checked")]
  .map((b) => runs.find((r) => r.id === b.value));

// The exercise's hand-in: the picker, what it asks, its runs or sweeps and its texts.
async function loadEvidence() {
  const r = await api(`/api/reports/evidence?exercise=${encodeURIComponent(EXERCISE)}`);
  if (!r.ok) { say("#series-error", `Your runs could not be listed: ${await reason(r)}`); return; }
  const fresh = await r.json();
  const textsChanged = !hand || hand.exercise.id !== fresh.exercise.id;
  hand = fresh;
  const pick = $("#exercise");
  pick.replaceChildren(...hand.handins.map((h) => el("option", { value: h.id, selected: h.id === EXERCISE }, h.title)));
  if (!hand.handins.some((h) => h.id === EXERCISE)) {
    pick.prepend(el("option", { value: EXERCISE, selected: true }, `${hand.exercise.title} (asks for no hand-in)`));
  }
  $("#asks").replaceChildren(el("p", {}, "What to hand in:"),
    el("ul", {}, ...hand.exercise.hand_in.map((t) => el("li", {}, t))));
  const timing = hand.exercise.timing_study;
  $("#run-step").hidden = timing;
  $("#sweep-step").hidden = !timing;
  runs = hand.runs;
  showRuns();
  showSweeps();
  if (textsChanged) loadTexts();
}

function showRuns() {
  const body = $("#runs tbody");
  body.replaceChildren();
  if (!runs.length) {
    body.append(el("tr", {}, el("td", { colspan: 4 },
      "No finished runs of this exercise yet: make them on the exercises page, then press \"Reload my runs\".")));
  }
  for (const run of runs) {
    const name = run.label || run.id.slice(0, 8);
    const box = el("input", { type: "checkbox", value: run.id, id: `pick-${run.id}`,
      "aria-label": `Pick run ${name} (${run.id.slice(0, 8)})` });
    body.append(el("tr", {}, el("td", {}, box), el("td", {}, el("label", { for: box.id }, name)),
      el("td", { class: "differs" }), el("td", {}, el("code", {}, run.id.slice(0, 8)))));
  }
  const n = hand.left_out.runs;
  say("#left-out", n ? `${n} other finished run(s) are not listed: they belong to other exercises or sweeps, or change what this exercise keeps fixed.` : "");
  showDiffers();
}

// Each row shows the parameters that differ among the ticked runs (among all while < 2 ticked).
function showDiffers() {
  const picked = ticked();
  const keys = differing(picked.length >= 2 ? picked : runs);
  document.querySelectorAll("#runs tbody tr").forEach((row, i) => {
    const run = runs[i];
    const cell = row.querySelector(".differs");
    if (run && cell) cell.textContent = keys.length ? keys.map((f) => `${f.label} = ${valueText(f, run.values[f.key])}`).join(", ") : "-";
  });
  say("#ticked", picked.length >= 2 ? describe(picked).line : "");
}

function showSweeps() {
  const body = $("#sweeps tbody");
  body.replaceChildren();
  if (!hand.sweeps.length) {
    body.append(el("tr", {}, el("td", { colspan: 4 },
      "No finished sweeps of this exercise yet: run one on the exercises page, then reload this page.")));
  }
  for (const sw of hand.sweeps) {
    const name = sw.label || sw.id.slice(0, 8);
    const box = el("input", { type: "checkbox", value: sw.id, id: `sweep-${sw.id}`,
      "aria-label": `Pick sweep ${name} (${sw.id.slice(0, 8)})` });
    const g = sw.grid;
    body.append(el("tr", {}, el("td", {}, box), el("td", {}, el("label", { for: box.id }, name)),
      el("td", {}, `ranks ${g.ranks.join(", ")}; grains ${g.grains.join(", ")}; ${g.repeats} run(s) per point`),
      el("td", {}, el("code", {}, sw.id.slice(0, 8)))));
  }
  const n = hand.left_out.sweeps;
  say("#sweeps-left-out", n ? `${n} other finished sweep(s) belong to other exercises.` : "");
}

function describe(picked) {
  const keys = differing(picked);
  const names = keys.map((f) => lower(f.label));
  if (keys.length === 1) return { keys, note: "", line: `The ticked runs differ in the ${names[0]} alone: a one-at-a-time series.` };
  if (keys.length === 0) {
    const note = "These runs have the same parameters: the series varies nothing.";
    return { keys, note, line: note };
  }
  const note = `This series changes the ${names.join(" and the ")} at once; the rubric asks for one parameter at a time.`;
  return { keys, note, line: note };
}

async function addSeries() {
  say("#series-error", "");
  const picked = ticked();
  if (picked.length < 2) {
    say("#series-error", "Tick at least two runs to compare (three or more make a better series).");
    ($("#runs input[type=checkbox]") || $("#reload-runs")).focus();
    return;
  }
  const { keys, note } = describe(picked);
  const title = $("#series-title").value.trim() || (keys.length === 1 ? lower(keys[0].label) : `series ${series.length + 1}`);
  const n = series.length ? Math.max(...series.map((s) => s.n)) + 1 : 1;
  const lines = [];
  for (const run of picked) {
    const r = await api(`/api/runs/${run.id}/trajectory?max_frames=150&max_grains=1`);
    if (!r.ok) { say("#series-error", `The path of run ${run.label || run.id} could not be read: ${await reason(r)}`); return; }
    const t = await r.json();
    lines.push({ run: run.id, label: run.label || run.id.slice(0, 8),
      x: t.position.map((p) => p[0][0] - t.position[0][0][0]), y: t.position.map((p) => p[0][2]) });
  }
  const values = keys.length === 1
    ? picked.map((run) => valueText(keys[0], run.values[keys[0].key])).join(", ")
    : lines.map((l) => l.label).join(", ");
  const fig = {
    id: `f${n}`, kind: "lab", series: `s${n}`, title: `Grain paths as the ${title} varies`,
    x: { label: "streamwise distance from the start x", unit: "m", quantity: "x" },
    y: { label: "height of the grain's centre z", unit: "m", quantity: "z" },
    lines: lines.map(({ run, label }) => ({ run, label })),
    caption: keys.length === 1
      ? `Paths of the grain as the ${lower(keys[0].label)} varies: ${values}; all other parameters are held fixed.`
      : `Paths of the grain for ${values}.`,
  };
  const entry = { n, id: `s${n}`, title, varied: keys.length === 1 ? keys[0].key : undefined,
    runs: picked.map((r) => ({ id: r.id, label: r.label || "" })), fig };
  series.push(entry);

  const captionId = `caption-${n}`;
  const caption = el("textarea", { id: captionId, rows: 2 });
  caption.value = fig.caption;
  caption.addEventListener("input", () => { fig.caption = caption.value; });
  const remove = el("button", { type: "button", class: "secondary small" }, `Remove series ${n}`);
  const figure = el("figure", { "aria-labelledby": `series-head-${n}` },
    el("h3", { id: `series-head-${n}` }, `Series ${n}: ${title} (${picked.length} runs)`),
    note ? el("p", { class: "warn" }, note) : null,
    overlay(fig, lines),
    el("figcaption", { class: "field" }, el("label", { for: captionId }, `Caption of figure ${n}`),
      el("p", { class: "hint" }, "Say which parameter varies and which stay fixed."), caption),
    remove);
  remove.addEventListener("click", () => {
    series.splice(series.indexOf(entry), 1);
    figure.remove();
    say("#result", `Series ${n} removed.`);
    $("#series-title").focus();
  });
  $("#series").append(figure);
  document.querySelectorAll("#runs input:checked").forEach((b) => { b.checked = false; });
  showDiffers();
  $("#series-title").value = "";
  caption.focus();
}

function loadTexts() {
  const box = $("#texts");
  box.replaceChildren();
  for (const c of hand.texts) {
    const id = `text-${c.id}`;
    const count = el("span", { id: `${id}-count` });
    const area = el("textarea", { id, rows: 6, "data-criterion": c.id,
      "aria-describedby": `${id}-hint ${id}-count` });
    const counted = () => {
      const n = area.value.trim().split(/\s+/).filter(Boolean).length;
      count.textContent = `${n} word${n === 1 ? "" : "s"}${n < MIN_WORDS ? ` (write at least ${MIN_WORDS})` : ""}`;
    };
    area.addEventListener("input", counted);
    counted();
    box.append(el("div", { class: "field" }, el("label", { for: id }, c.label),
      el("p", { class: "hint", id: `${id}-hint` }, c.hint),
      area, el("p", { class: "hint" }, count)));
  }
}

// Figures of the student's own: the file and its meta (title, axis labels) go with the draft.
const own = [];
const OWN_BYTES = 5 * 1024 * 1024; // the bundle's limit per file

function base64Of(file) {
  return new Promise((resolve, reject) => {
    const reader = new FileReader();
    reader.onload = () => resolve(String(reader.result).split(",", 2)[1]);
    reader.onerror = () => reject(reader.error);
    reader.readAsDataURL(file);
  });
}

async function addOwn() {
  say("#own-error", "");
  const file = $("#own-file").files[0];
  const kind = file && (file.type === "image/png" ? "png" : file.type === "image/svg+xml" ? "svg" : null);
  if (!kind) { say("#own-error", "Choose a PNG or SVG file first."); $("#own-file").focus(); return; }
  if (file.size > OWN_BYTES) {
    say("#own-error", `${file.name} is ${(file.size / 1048576).toFixed(1)} MiB; a figure may hold at most 5 MiB.`);
    $("#own-file").focus();
    return;
  }
  const title = $("#own-name").value.trim();
  if (kind === "png" && !title) { say("#own-error", "Give the figure a title: a PNG carries none the grader can read."); $("#own-name").focus(); return; }
  const n = own.length ? Math.max(...own.map((o) => o.n)) + 1 : 1;
  const name = `figures/own-${n}.${kind}`;
  const files = { [name]: await base64Of(file) };
  const fig = { id: `own-${n}`, kind, file: name, caption: $("#own-caption").value.trim() };
  if (kind === "png") {
    const meta = { title, x_label: $("#own-x").value.trim(), y_label: $("#own-y").value.trim(), caption: fig.caption };
    fig.meta = `figures/own-${n}.json`;
    files[fig.meta] = btoa(String.fromCharCode(...new TextEncoder().encode(JSON.stringify(meta))));
  }
  const entry = { n, fig, files };
  own.push(entry);
  const remove = el("button", { type: "button", class: "secondary small" }, `Remove figure ${file.name}`);
  const item = el("li", {}, `${file.name}: ${title || "(the SVG's own title)"}. `, remove);
  remove.addEventListener("click", () => { own.splice(own.indexOf(entry), 1); item.remove(); $("#own-file").focus(); });
  $("#own-list").append(item);
  for (const id of ["#own-file", "#own-name", "#own-x", "#own-y", "#own-caption"]) $(id).value = "";
  say("#result", `Figure ${file.name} added.`);
}

const pickedSweeps = () => [...document.querySelectorAll("#sweeps input:checked")].map((b) => b.value);

// What is missing before a hand-in, with the field to go to; null when nothing is.
function missing() {
  if (hand.exercise.timing_study) {
    if (!pickedSweeps().length) return ["Pick at least one sweep first (step 1).", $("#sweeps input") || $("#exercise")];
  } else if (!series.length && !own.length) {
    return ["Add at least one series of runs or a figure of your own first (step 1).", $("#series-title")];
  }
  for (const a of document.querySelectorAll("#texts textarea")) {
    if (!a.value.trim()) {
      const c = hand.texts.find((x) => x.id === a.dataset.criterion);
      return [`Write the text for ${c ? c.label : a.dataset.criterion} (step 2).`, a];
    }
  }
  return null;
}

function draft() {
  const text = {};
  document.querySelectorAll("#texts textarea").forEach((a) => { text[a.dataset.criterion] = a.value; });
  const timing = hand.exercise.timing_study;
  return {
    student: { name: me.name, id: $("#student-id").value.trim() || me.name, login: me.name },
    exercise: EXERCISE, text,
    series: timing ? [] : series.map((s) => ({ id: s.id, title: s.title, ...(s.varied ? { varied: s.varied } : {}), runs: s.runs })),
    figures: [...(timing ? [] : series.map((s) => s.fig)), ...own.map((o) => o.fig)],
    ...(timing ? { sweeps: pickedSweeps().map((id) => ({ id })) } : {}),
  };
}

// The request body: the draft and its own figures' files (base64).
const body = () => ({ report: draft(), files: Object.assign({}, ...own.map((o) => o.files)) });

const WORDS = { "/api/reports/bundle": ["Making the bundle...", "Not exported"],
  "/api/reports/check": ["Checking...", "Not checked"], "/api/reports": ["Submitting...", "Not submitted"],
  "/api/reports/report.pdf": ["Making the PDF...", "No PDF"], "/api/reports/report.html": ["Making the page...", "No page"] };

async function handIn(button, path, done) {
  say("#result", "");
  say("#result-error", "");
  const gap = missing();
  if (gap) { say("#result-error", gap[0]); gap[1].focus(); return; }
  const [doing, refused] = WORDS[path];
  await busy(button, async () => {
    say("#result", doing);
    let r;
    try {
      r = await postJSON(path, body());
    } catch (e) {
      say("#result", "");
      say("#result-error", `The lab did not answer (${e.message}); nothing was handed in.`);
      return;
    }
    if (!r.ok) {
      say("#result", "");
      say("#result-error", `${refused}: ${await reason(r)}`);
      return;
    }
    await done(r);
  });
}

async function checked(r) {
  const data = await r.json();
  $("#checked").hidden = false;
  $("#findings").replaceChildren(...data.findings.map((f) =>
    el("li", { class: f.ok ? "ok" : "warn" }, `${f.ok ? "Done" : "To do"}: ${f.text}`)));
  $("#instructor-checks").replaceChildren(...data.checks.map((c) => el("li", {}, c)));
  $("#instructor-checks-head").hidden = !data.checks.length;
  $("#rubric-reading").replaceChildren(...data.criteria.map((c) =>
    el("li", {}, `${c.name}: level ${c.score} of 5, ${c.summary}` +
      (c.shortcomings.length ? ` (to raise it: ${c.shortcomings.join("; ")})` : ""))));
  const todo = data.findings.filter((f) => !f.ok).length;
  say("#result", todo ? `Checked: ${todo} thing(s) to do before you submit (nothing was kept).`
    : "Checked: the draft has what the exercise asks for (nothing was kept).");
}

function printed(kind) {
  return async (r) => {
    const name = fileName(r, `report-${EXERCISE}.${kind}`);
    download(await r.blob(), name);
    say("#result", `Printable report saved as ${name} (not submitted).`);
  };
}

async function submitted(r) {
  const data = await r.json();
  const warn = data.warnings.length ? ` Note: ${data.warnings.join(" ")}` : "";
  say("#result", `Submitted: version ${data.version} of your report (earlier versions are kept).${warn}`);
  await listMine();
}

async function exported(r) {
  const name = fileName(r, `report-${EXERCISE}.zip`);
  download(await r.blob(), name);
  const warnings = Number(r.headers.get("X-Sedlab-Warnings") || 0);
  say("#result", `Bundle exported as ${name} (not submitted).` +
    (warnings ? ` ${warnings} run(s) are not yours in the lab; submit to see which.` : ""));
}

async function listMine() {
  const r = await api("/api/reports");
  if (!r.ok) { say("#result-error", `Your reports could not be listed: ${await reason(r)}`); return; }
  const mine = await r.json();
  if (!mine.length) { $("#mine").replaceChildren(el("li", {}, "None yet.")); return; }
  $("#mine").replaceChildren(...mine.map((rep) => {
    const versions = rep.versions.map((v) => el("a", { href: `/api/reports/${rep.id}/versions/${v.version}` },
      `v${v.version} (${new Date(v.created * 1000).toLocaleString()})`));
    const links = versions.flatMap((a, i) => (i ? [", ", a] : [a]));
    const graded = !rep.grade ? "not graded yet"
      : rep.grade.state === "awaiting release"
        ? `v${rep.grade.version} graded, awaiting release by your instructor`
        : el("a", { href: `/api/reports/${rep.id}/feedback` }, `feedback on v${rep.grade.version}`);
    return el("li", {}, `${rep.exercise}: ${rep.versions.length} version(s): `, ...links, "; ", graded);
  }));
}

// ---- grading (instructor) --------------------------------------------------------------------

async function gradeAll(button) {
  say("#grade-error", "");
  await busy(button, async () => {
    const verify = $("#verify").checked;
    say("#grade-status", verify ? "Grading, re-running every run of each report (this takes a while)..." : "Grading...");
    const r = await postJSON("/api/reports/grade", { exercise: EXERCISE, verify });
    if (!r.ok) { say("#grade-status", ""); say("#grade-error", `Not graded: ${await reason(r)}`); return; }
    const data = await r.json();
    const s = data.summary;
    say("#grade-status", `${s.graded} of ${s.submissions} report(s) graded.`);
    await refresh();
  });
}

function scoreCell(g) {
  if (g.error) return el("td", {}, el("span", { class: "error" }, `Not graded: ${g.error}`));
  const items = g.criteria.map((c) => el("li", {}, `${c.id}: ${c.score}/5`,
    c.override_from !== null && c.override_from !== undefined
      ? el("span", { class: "warn" }, ` (overridden; the grader gave ${c.override_from}: ${c.override_reason})`)
      : null));
  const waiting = g.held || g.criteria.some((c) => c.held);
  return el("td", {}, el("ul", {}, ...items),
    el("strong", {}, g.total === null ? "Total held" : `Total ${g.total}`),
    !g.review.length ? null : waiting
      ? el("p", { class: "warn" }, `Needs a human look: ${g.review.join("; ")}`)
      : el("p", { class: "hint" }, `Looked at by the instructor: ${g.review.join("; ")}`));
}

function evidenceCell(g) {
  return el("td", {}, ...g.criteria.map((c) => el("details", {},
    el("summary", {}, `${c.id}: ${c.summary}`),
    el("ul", {}, ...c.evidence.map((e) => el("li", {}, e))))),
    ...(g.verify || []).map((v) => el("p", { class: "hint" }, `Re-run: ${v}`)));
}

function overrideForm(rep) {
  const g = rep.grade;
  const name = g.student.name || rep.owner;
  const id = (k) => `override-${rep.id}-${k}`;
  const crit = el("select", { id: id("criterion"), name: "criterion", required: true },
    ...g.criteria.map((c) => el("option", { value: c.id },
      c.name.startsWith(`${c.id}.`) ? c.name : `${c.id}: ${c.name}`)));
  const form = el("form", { "aria-label": `Override a score of ${name}` },
    el("fieldset", { class: "override" },
      el("legend", { class: "visually-hidden" }, `Override a score of ${name}`),
      el("label", { for: id("criterion") }, "Criterion", crit),
      el("label", { for: id("score") }, "New score (1 to 5)",
        el("input", { id: id("score"), name: "score", type: "number", min: 1, max: 5, step: 1, required: true })),
      el("label", { for: id("reason") }, "Reason (shown to the student)",
        el("input", { id: id("reason"), name: "reason", required: true, minlength: 3, maxlength: 2000 })),
      el("button", {}, "Override")));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    say("#grade-error", "");
    const f = new FormData(form);
    await busy(form.querySelector("button"), async () => {
      const o = await postJSON(`/api/reports/${rep.id}/override`,
        { criterion: f.get("criterion"), score: Number(f.get("score")), reason: f.get("reason") });
      if (!o.ok) { say("#grade-error", `Override not kept: ${await reason(o)}`); return; }
      say("#grade-status", `Override kept: ${f.get("criterion")} of ${name} is now ${f.get("score")}.`);
      await refresh();
    });
  });
  return form;
}

async function showGrades() {
  const r = await api("/api/reports");
  if (!r.ok) { say("#grade-error", `The reports could not be listed: ${await reason(r)}`); return; }
  const reports = (await r.json()).filter((rep) => rep.exercise === EXERCISE);
  const body = $("#grades tbody");
  body.replaceChildren();
  const graded = reports.filter((rep) => rep.grade);
  if (!graded.length) {
    body.append(el("tr", {}, el("td", { colspan: 4 }, reports.length
      ? `${reports.length} report(s) submitted, none graded yet: press "Grade all submitted reports".`
      : "No reports submitted yet.")));
  }
  for (const rep of graded) {
    const g = rep.grade;
    const who = el("td", {}, g.student.name || rep.owner, el("br"),
      el("span", { class: "hint" }, `id ${g.student.id || "-"}, v${g.version} of ${rep.versions.length}`));
    const feedback = el("button", { type: "button", class: "secondary small" }, "Feedback page");
    feedback.addEventListener("click", () => openFeedback(rep.id));
    who.append(el("br"), feedback, el("br"), stateLine(rep.release));
    body.append(el("tr", {}, who, scoreCell(g), evidenceCell(g),
      el("td", {}, g.error ? "" : overrideForm(rep))));
  }
}

async function openFeedback(id) {
  const r = await api(`/api/reports/${id}/feedback`);
  if (!r.ok) { say("#grade-error", `No feedback page: ${await reason(r)}`); return; }
  const url = URL.createObjectURL(new Blob([await r.text()], { type: "text/html" }));
  window.open(url, "_blank", "noopener");
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

// A download link would not send the token: the file is fetched and saved.
async function getFile(button, path, name, where) {
  say(`#${where}-error`, "");
  await busy(button, async () => {
    const r = await api(path);
    if (!r.ok) { say(`#${where}-error`, `No ${name}: ${await reason(r)}`); return; }
    download(await r.blob(), name);
    say(`#${where}-status`, `Downloaded ${name}.`);
  });
}

// ---- review and release (instructor) ---------------------------------------------------------

function stateLine(release) {
  return el("span", { class: `state state-${release.state.replace(" ", "-")}` }, release.words);
}

const when = (t) => new Date(t * 1000).toLocaleString();

// The bank's comments for this report's criteria at their levels, to pick and then edit.
function bankList(g, bank, listId) {
  const texts = g.criteria.flatMap((c) =>
    ((bank[c.id] || {})[String(c.score)] || []).map((x) => `${c.id}: ${x.text}`));
  return el("datalist", { id: listId }, ...texts.map((t) => el("option", { value: t })));
}

function decisionForm(row, bank) {
  const g = row.grade;
  const name = g.student.name || row.owner;
  const id = (k) => `review-${row.id}-${k}`;
  const crit = el("select", { id: id("criterion"), name: "criterion" },
    ...g.criteria.map((c) => el("option", { value: c.id }, `${c.id}: ${c.score}/5`)));
  const form = el("form", { "aria-label": `Decide the held report of ${name}` },
    el("fieldset", { class: "override" },
      el("legend", { class: "visually-hidden" }, `Decide the held report of ${name}`),
      el("label", { for: id("comment") }, "Comment (kept in the audit log; pick one from the comment bank and edit it, or write your own)",
        el("input", { id: id("comment"), name: "comment", list: id("bank"), required: true, minlength: 3, maxlength: 2000 })),
      bankList(g, bank, id("bank")),
      el("button", { name: "decision", value: "accept" }, "Accept the grader's scores"),
      el("button", { name: "decision", value: "keep", class: "secondary" }, "Keep held"),
      el("label", { for: id("criterion") }, "Criterion", crit),
      el("label", { for: id("score") }, "Score (1 to 5)",
        el("input", { id: id("score"), name: "score", type: "number", min: 1, max: 5, step: 1 })),
      el("button", { name: "decision", value: "edit", class: "secondary" }, "Set this score")));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    say("#release-error", "");
    const f = new FormData(form);
    const decision = ev.submitter ? ev.submitter.value : "accept";
    const body = { decision, comment: f.get("comment") };
    if (decision === "edit") {
      body.criterion = f.get("criterion");
      if (f.get("score")) body.score = Number(f.get("score"));
    }
    await busy(ev.submitter || form.querySelector("button"), async () => {
      const r = await postJSON(`/api/reports/${row.id}/review`, body);
      if (!r.ok) { say("#release-error", `Decision not kept: ${await reason(r)}`); return; }
      const done = await r.json();
      say("#release-status", `${name}: ${done.release.words}.`);
      await refresh();
    });
  });
  return form;
}

async function showReview() {
  const r = await api(`/api/courses/${encodeURIComponent(me.course)}/review`);
  if (!r.ok) { say("#release-error", `The review queue could not be read: ${await reason(r)}`); return; }
  const data = await r.json();
  const c = data.counts;
  $("#release").textContent = `Release grades for ${data.course}`;
  $("#release").disabled = c.to_release === 0;
  const last = data.last_release
    ? ` Last release: ${when(data.last_release.created)} by ${data.last_release.by}.`
    : " Nothing released yet.";
  say("#release-counts", `${c.to_release} report(s) will go out, ${c.held} stay held` +
    (c.already_released ? `, ${c.already_released} already released` : "") +
    (c.not_graded ? `, ${c.not_graded} not graded` : "") + "." + last);
  const body = $("#queue tbody");
  body.replaceChildren();
  if (!data.queue.length) body.append(el("tr", {}, el("td", { colspan: 3 }, "No report is held.")));
  for (const row of data.queue) {
    const g = row.grade;
    const decided = row.decisions.filter((d) => d.version === g.version);
    body.append(el("tr", {},
      el("td", {}, g.student.name || row.owner, el("br"),
        el("span", { class: "hint" }, `${row.exercise}, v${g.version}`)),
      el("td", {}, el("ul", {}, ...row.release.reasons.map((x) => el("li", {}, x))),
        ...decided.map((d) => el("p", { class: "hint" },
          `${d.decision} by ${d.by}, ${when(d.created)}: ${d.comment}`))),
      el("td", {}, decisionForm(row, data.comment_bank || {}))));
  }
}

// A change to the whole course (a release, the class check); the status line says what it did.
async function courseAction(button, what, failed, words) {
  say("#release-error", "");
  await busy(button, async () => {
    const r = await api(`/api/courses/${encodeURIComponent(me.course)}/${what}`, { method: "POST" });
    if (!r.ok) { say("#release-error", `${failed}: ${await reason(r)}`); return; }
    say("#release-status", words(await r.json()));
  });
  await refresh();
}

const released = (done) => `Released ${done.course} (release ${done.id}): ` +
  `${done.released} report(s) went out, ${done.held} stay held.`;
const checkedClass = (done) => `${done.checked} report(s) checked: ` + (done.findings.length
  ? `${done.findings.length} finding(s), ${done.held} report(s) held for your decision.`
  : "no shared work found.");

async function refresh() {
  await showGrades();
  await showReview();
}

// ---- the page --------------------------------------------------------------------------------

async function show() {
  me = await whoami();
  $("#builder").hidden = !me || me.instructor;
  $("#grading").hidden = !me || !me.instructor;
  if (!me) return;
  if (me.instructor) { await refresh(); return; }
  await loadEvidence();
  await listMine();
}

function wire() {
  $("#login").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const button = ev.target.querySelector("button");
    await busy(button, async () => {
      const form = new FormData(ev.target);
      const r = await postJSON("/api/session", { course: form.get("course").trim(),
        login: form.get("login").trim(), password: form.get("password") });
      ev.target.querySelector('[name="password"]').value = "";
      if (!r.ok) { say("#who-error", `No session: ${await reason(r)}`); return; }
      await show();
    });
  });
  $("#teacher").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    token = new FormData(ev.target).get("token").trim();
    sessionStorage.setItem(TOKEN_KEY, token);
    useBearer(token);
    ev.target.reset();
    await show();
  });
  $("#sign-out").addEventListener("click", async () => {
    forgetToken();
    $("#teacher-box").hidden = false;
    await show();
  });
  $("#runs").addEventListener("change", () => { say("#series-error", ""); showDiffers(); });
  $("#reload-runs").addEventListener("click", () => busy($("#reload-runs"), loadEvidence));
  $("#exercise").addEventListener("change", async () => {
    EXERCISE = $("#exercise").value;
    history.replaceState(null, "", `?exercise=${encodeURIComponent(EXERCISE)}`);
    series.splice(0, series.length);
    $("#series").replaceChildren();
    $("#checked").hidden = true;
    own.splice(0, own.length);
    $("#own-list").replaceChildren();
    await loadEvidence();
  });
  $("#add-own").addEventListener("click", () => busy($("#add-own"), addOwn));
  $("#check").addEventListener("click", () => handIn($("#check"), "/api/reports/check", checked));
  $("#print-pdf").addEventListener("click", () => handIn($("#print-pdf"), "/api/reports/report.pdf", printed("pdf")));
  $("#print-html").addEventListener("click", () => handIn($("#print-html"), "/api/reports/report.html", printed("html")));
  $("#add-series").addEventListener("click", () => busy($("#add-series"), addSeries));
  $("#series-title").addEventListener("keydown", (ev) => {
    if (ev.key === "Enter") { ev.preventDefault(); $("#add-series").click(); }
  });
  $("#submit").addEventListener("click", () => handIn($("#submit"), "/api/reports", submitted));
  $("#export").addEventListener("click", () => handIn($("#export"), "/api/reports/bundle", exported));
  $("#grade").addEventListener("click", () => gradeAll($("#grade")));
  $("#gradebook").addEventListener("click",
    () => getFile($("#gradebook"), "/api/reports/gradebook.csv", "gradebook.csv", "grade"));
  $("#release").addEventListener("click",
    () => courseAction($("#release"), "release", "Not released", released));
  $("#integrity").addEventListener("click",
    () => courseAction($("#integrity"), "integrity", "Not checked", checkedClass));
  for (const kind of ["canvas", "canvas-feedback", "moodle"]) {
    $(`#${kind}`).addEventListener("click", () => getFile($(`#${kind}`),
      `/api/courses/${encodeURIComponent(me.course)}/gradebook/${kind}.csv?exercise=${encodeURIComponent(EXERCISE)}`,
      `${kind}.csv`, "release"));
  }
}

wire();
show();
