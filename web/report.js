// The report builder (students) and the class grading view (instructor). No build step.
const $ = (sel) => document.querySelector(sel);
const EXERCISE = new URLSearchParams(location.search).get("exercise") || "single-grain-study";
let token = sessionStorage.getItem("sedlab_instructor") || "";
const series = [];

function api(path, options = {}) {
  const headers = { ...(options.headers || {}) };
  if (token) headers.Authorization = `Bearer ${token}`;
  return fetch(path, { credentials: "same-origin", ...options, headers });
}

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  for (const c of children) node.append(c);
  return node;
}

const SVG = "http://www.w3.org/2000/svg";
function svgEl(tag, attrs = {}, text = "") {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text) node.textContent = text;
  return node;
}

// One overlay figure: grain paths z against x, titled, axes labelled with units, a legend.
function overlay(fig, lines) {
  const W = 560, H = 340, L = 70, R = 20, T = 36, B = 50;
  const xs = lines.flatMap((l) => l.x), ys = lines.flatMap((l) => l.y);
  const [x0, x1] = [Math.min(0, ...xs), Math.max(...xs, 1e-9)];
  const [y0, y1] = [0, Math.max(...ys, 1e-9)];
  const px = (x) => L + ((x - x0) / (x1 - x0)) * (W - L - R);
  const py = (y) => H - B - ((y - y0) / (y1 - y0)) * (H - T - B);
  const svg = svgEl("svg", { viewBox: `0 0 ${W} ${H}`, width: W, height: H, role: "img" });
  svg.append(svgEl("title", {}, fig.title));
  svg.append(svgEl("text", { x: W / 2, y: 20, "text-anchor": "middle", class: "title" }, fig.title));
  svg.append(svgEl("text", { x: (L + W - R) / 2, y: H - 10, "text-anchor": "middle", class: "xlabel" },
    `${fig.x.label} (${fig.x.unit})`));
  svg.append(svgEl("text", { x: 16, y: (T + H - B) / 2, transform: `rotate(-90 16 ${(T + H - B) / 2})`,
    "text-anchor": "middle", class: "ylabel" }, `${fig.y.label} (${fig.y.unit})`));
  svg.append(svgEl("rect", { x: L, y: T, width: W - L - R, height: H - T - B, fill: "none", stroke: "#888" }));
  for (const [v, pos] of [[x0, "start"], [x1, "end"]]) {
    svg.append(svgEl("text", { x: px(v), y: H - B + 16, "text-anchor": pos, class: "tick" }, v.toPrecision(2)));
  }
  svg.append(svgEl("text", { x: L - 6, y: py(y1) + 4, "text-anchor": "end", class: "tick" }, y1.toPrecision(2)));
  const colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];
  lines.forEach((l, i) => {
    const d = l.x.map((x, k) => `${k ? "L" : "M"}${px(x).toFixed(1)},${py(l.y[k]).toFixed(1)}`).join("");
    svg.append(svgEl("path", { d, fill: "none", stroke: colors[i % colors.length], "stroke-width": 1.5 }));
    svg.append(svgEl("text", { x: W - R - 6, y: T + 16 + 14 * i, "text-anchor": "end",
      fill: colors[i % colors.length], class: "legend" }, l.label));
  });
  return svg;
}

async function whoami() {
  const r = await api("/api/session");
  if (r.status === 401) {
    $("#who-line").textContent = "You have no session yet.";
    $("#login").hidden = false;
    return null;
  }
  const me = await r.json();
  $("#who-line").textContent = me.instructor ? "Signed in as the instructor." : `Signed in as ${me.name}.`;
  $("#login").hidden = true;
  return me;
}

async function loadRuns() {
  const runs = (await (await api("/api/runs")).json()).filter((r) => r.status === "succeeded");
  const body = $("#runs tbody");
  body.replaceChildren();
  for (const r of runs) {
    const box = el("input", { type: "checkbox", value: r.id, "aria-label": `pick run ${r.id.slice(0, 8)}` });
    body.append(el("tr", {}, el("td", {}, box), el("td", {}, r.id.slice(0, 8)), el("td", {}, r.label || "")));
  }
  return runs;
}

async function addSeries(runs) {
  const picked = [...document.querySelectorAll("#runs input:checked")].map((b) => b.value);
  if (picked.length === 0) return;
  const title = $("#series-title").value.trim() || `series ${series.length + 1}`;
  const id = `s${series.length + 1}`;
  const lines = [];
  for (const runId of picked) {
    const t = await (await api(`/api/runs/${runId}/trajectory?max_frames=150&max_grains=1`)).json();
    const x = t.position.map((p) => p[0][0] - t.position[0][0][0]);
    const y = t.position.map((p) => p[0][2]);
    const label = runs.find((r) => r.id === runId)?.label || runId.slice(0, 8);
    lines.push({ run: runId, label, x, y });
  }
  const fig = {
    id: `f${series.length + 1}`, kind: "lab", series: id, title: `Grain paths: ${title}`,
    x: { label: "streamwise distance from the start x", unit: "m", quantity: "x" },
    y: { label: "height of the grain's centre above the bed z", unit: "m", quantity: "z" },
    lines: lines.map(({ run, label }) => ({ run, label })),
    caption: `Paths of the grain as the ${title} varies (${lines.map((l) => l.label).join(", ")}); ` +
      "all other parameters are held fixed.",
  };
  series.push({ id, title, runs: picked.map((r) => ({ id: r, label: runs.find((x) => x.id === r)?.label || "" })), fig });
  const caption = el("textarea", { rows: 2, cols: 70, "aria-label": `caption of ${fig.title}` });
  caption.value = fig.caption;
  caption.addEventListener("input", () => { fig.caption = caption.value; });
  $("#series").append(el("figure", {}, overlay(fig, lines), el("figcaption", {}, caption)));
  document.querySelectorAll("#runs input:checked").forEach((b) => { b.checked = false; });
  $("#series-title").value = "";
}

async function loadTexts() {
  const rubric = await (await api("/api/rubric")).json();
  for (const c of rubric.criteria || []) {
    const area = el("textarea", { rows: 5, cols: 80, "data-criterion": c.id });
    $("#texts").append(el("label", {}, `${c.criterion}: ${c.excellent}`, el("br"), area));
  }
}

function draft(me) {
  const text = {};
  document.querySelectorAll("#texts textarea").forEach((a) => { text[a.dataset.criterion] = a.value; });
  return {
    student: { name: me.name, id: $("#student-id").value.trim() || me.name, login: me.name },
    exercise: EXERCISE, text,
    series: series.map((s) => ({ id: s.id, title: s.title, runs: s.runs })),
    figures: series.map((s) => s.fig),
  };
}

async function send(path, me) {
  return api(path, { method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify(draft(me)) });
}

async function listMine() {
  const mine = await (await api("/api/reports")).json();
  $("#mine").replaceChildren(...mine.map((r) => el("li", {},
    `${r.exercise}: ${r.versions.length} version(s) `,
    el("a", { href: `/api/reports/${r.id}/feedback` }, r.grade ? "feedback" : "not graded yet"))));
}

async function gradeAll() {
  $("#grade-status").textContent = "Grading...";
  const r = await api("/api/reports/grade", { method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ verify: $("#verify").checked }) });
  const data = await r.json();
  if (!r.ok) { $("#grade-status").textContent = data.detail; return; }
  $("#grade-status").textContent = `${data.summary.graded} of ${data.summary.submissions} graded.`;
  const reports = await (await api("/api/reports")).json();
  const body = $("#grades tbody");
  body.replaceChildren();
  for (const rep of reports) {
    const g = rep.grade;
    if (!g) continue;
    const scores = g.error ? g.error : g.criteria.map((c) => `${c.id} ${c.score}/5`).join(", ") + ` (total ${g.total})`;
    const evidence = el("details", {}, el("summary", {}, "evidence"),
      ...g.criteria.map((c) => el("div", {}, el("strong", {}, `${c.name}: ${c.summary}`),
        el("ul", {}, ...c.evidence.map((e) => el("li", {}, e))))));
    const form = el("form", {}, el("input", { name: "criterion", size: 2, placeholder: "A", required: "" }),
      el("input", { name: "score", type: "number", min: 1, max: 5, required: "" }),
      el("input", { name: "reason", placeholder: "reason", required: "", minlength: 3 }), el("button", {}, "Override"));
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const f = new FormData(form);
      const o = await api(`/api/reports/${rep.id}/override`, { method: "POST",
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ criterion: f.get("criterion"), score: Number(f.get("score")), reason: f.get("reason") }) });
      $("#grade-status").textContent = o.ok ? "Override kept." : (await o.json()).detail;
      if (o.ok) gradeAll();
    });
    body.append(el("tr", {}, el("td", {}, g.student.name), el("td", {}, scores), el("td", {}, evidence), el("td", {}, form)));
  }
}

async function start() {
  $("#login").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    await api("/api/session", { method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ name: new FormData(ev.target).get("name") }) });
    start();
  });
  $("#teacher").addEventListener("submit", (ev) => {
    ev.preventDefault();
    token = new FormData(ev.target).get("token");
    sessionStorage.setItem("sedlab_instructor", token);
    start();
  });
  const me = await whoami();
  if (!me) return;
  if (me.instructor) {
    $("#grading").hidden = false;
    $("#builder").hidden = true;
    $("#grade").onclick = gradeAll;
    return;
  }
  $("#builder").hidden = false;
  const runs = await loadRuns();
  if (!$("#texts").children.length) await loadTexts();
  $("#add-series").onclick = () => addSeries(runs);
  $("#export").onclick = async () => {
    const r = await send("/api/reports/bundle", me);
    if (!r.ok) { $("#result").textContent = (await r.json()).detail; return; }
    const url = URL.createObjectURL(await r.blob());
    el("a", { href: url, download: `report-${EXERCISE}.zip` }).click();
    $("#result").textContent = "Bundle exported.";
  };
  $("#submit").onclick = async () => {
    const r = await send("/api/reports", me);
    const data = await r.json();
    $("#result").textContent = r.ok
      ? `Submitted: version ${data.version}.${data.warnings.length ? " " + data.warnings.join(" ") : ""}`
      : data.detail;
    listMine();
  };
  listMine();
}

start();
