// The timing sweep of an exercise (ranks x grain counts x modes x repeats): its form, its
// progress, its timing table and its speedup and efficiency charts, drawn from the table.
import * as api from "./api.js";
import { formatG, short } from "./format.js";
import { el } from "./form.js";
import { figureLinks, linePlot, savableFigure } from "./plot.js";

const POLL_MS = 700;
const LIST = /^\s*\d+(\s*[, ]\s*\d+)*\s*$/;
const FILE_WORDS = {
  "table.csv": "the timing table (CSV, one row per mode, grain count and rank count)",
  "fits.csv": "the Amdahl fits (CSV)",
  "weak.csv": "the weak-scaling rows (CSV; empty unless grains per rank recur)",
  "model.csv": "the machine model's predicted strong and weak scaling, 1 to 1e5 ranks (CSV)",
  "table.json": "everything above as JSON",
};
const MODE_WORDS = (modes) => modes.join(" and ");

function plural(n, word) {
  return `${n} ${word}${n === 1 ? "" : "s"}`;
}

function num(x, digits = 3) {
  return x === null || x === undefined ? "" : formatG(x, digits);
}

// One input of the sweep form: a list of whole numbers, a whole number, or a choice of modes.
class SweepField {
  constructor(field, start) {
    this.field = field;
    this.name = field.key.replace(/^sweep\./, "");
    const id = `sweep-${this.name}`;
    const describedBy = `${id}-help ${id}-error`;
    this.error = el("p", { class: "error", id: `${id}-error`, "aria-live": "polite" });
    this.root = el("div", { class: "field", "data-key": field.key });
    const range = `from ${formatG(field.min)} to ${formatG(field.max)}`;
    if (field.choices) {
      this.input = el(
        "select",
        { id, "aria-describedby": describedBy },
        ...field.choices.map((c, i) =>
          el("option", { value: String(i), text: MODE_WORDS(c), selected: JSON.stringify(c) === JSON.stringify(start) }),
        ),
      );
      this.help = `one run of every point in each mode chosen; default ${MODE_WORDS(start)}`;
    } else {
      const list = field.kind === "list";
      this.input = el("input", {
        id,
        type: "text",
        inputmode: list ? "text" : "numeric",
        autocomplete: "off",
        spellcheck: "false",
        value: list ? start.join(", ") : String(start),
        "aria-describedby": describedBy,
      });
      this.help = list
        ? `whole numbers ${range}, separated by commas; this exercise's values ${start.join(", ")}`
        : `a whole number ${range}; this exercise's value ${start}`;
    }
    this.start = start;
    this.root.append(
      el("label", { for: id, text: field.label || field.key }),
      this.input,
      el("p", { class: "help", id: `${id}-help` }, el("code", { text: field.key }), ` ${this.help}.`,
        field.source ? el("br") : "", field.source ? el("span", { class: "description", text: field.source }) : ""),
      this.error,
    );
    this.input.addEventListener("input", () => this.check());
    this.input.addEventListener("change", () => this.check());
  }

  // {value, message}
  check() {
    const f = this.field;
    let value;
    let message = "";
    if (f.choices) {
      value = f.choices[Number(this.input.value)];
    } else if (f.kind === "list") {
      const text = this.input.value;
      if (!LIST.test(text)) {
        message = `expected whole numbers separated by commas, got "${text.trim()}"`;
      } else {
        value = [...new Set(text.split(/[\s,]+/).filter(Boolean).map(Number))].sort((a, b) => a - b);
        const bad = value.find((v) => v < f.min || v > f.max);
        if (bad !== undefined) message = `${bad} is outside this exercise's range; allowed ${formatG(f.min)} to ${formatG(f.max)}`;
      }
    } else {
      const text = this.input.value.trim();
      value = Number(text);
      if (!/^\d+$/.test(text)) message = `expected a whole number, got "${text}"`;
      else if (value < f.min || value > f.max) {
        message = `${value} is outside this exercise's range; allowed ${formatG(f.min)} to ${formatG(f.max)}`;
      }
    }
    this.show(message);
    return { value, message };
  }

  show(message) {
    this.error.textContent = message ? `${this.field.key}: ${message}` : "";
    this.input.setAttribute("aria-invalid", String(Boolean(message)));
  }

  reset() {
    if (this.field.choices) {
      this.input.value = String(this.field.choices.findIndex((c) => JSON.stringify(c) === JSON.stringify(this.start)));
    } else this.input.value = Array.isArray(this.start) ? this.start.join(", ") : String(this.start);
    this.check();
  }
}

export class SweepPanel {
  // $: getElementById.
  constructor($) {
    this.$ = $;
    this.timer = null;
    this.sweep = null;
    this.fields = [];
    $("sweep-form").addEventListener("submit", (ev) => this.submit(ev));
    $("sweep-reset").addEventListener("click", () => {
      this.fields.forEach((f) => f.reset());
      $("sweep-error").textContent = "";
    });
    $("sweep-cancel").addEventListener("click", () => this.cancel());
    $("sweep-fields").addEventListener("input", () => this.count());
  }

  // Shows the panel for an exercise with a `sweep`, hides it otherwise.
  async show(ex) {
    const $ = this.$;
    this.stop();
    this.exercise = ex;
    $("sweep").hidden = !ex.sweep;
    if (!ex.sweep) return;
    this.fields = (ex.fields || [])
      .filter((f) => f.key.startsWith("sweep."))
      .map((f) => new SweepField(f, ex.sweep[f.key.slice(6)]));
    $("sweep-fields").replaceChildren(...this.fields.map((f) => f.root));
    $("sweep-error").textContent = "";
    $("sweep-progress-box").hidden = true;
    $("sweep-result").hidden = true;
    this.count();
    // carry on with this exercise's latest sweep (after a reload, say)
    try {
      const mine = (await api.sweeps()).filter((s) => s.label.startsWith(`${ex.id}:`));
      const last = mine.at(-1);
      if (last && this.exercise === ex) this.follow(await api.sweepNow(last));
    } catch {
      /* no sweeps yet, or the service is busy: the form is there */
    }
  }

  read() {
    const out = {};
    const bad = [];
    for (const f of this.fields) {
      const { value, message } = f.check();
      out[f.name] = value;
      if (message) bad.push(f);
    }
    return { values: out, bad };
  }

  count() {
    const { values, bad } = this.read();
    const ex = this.exercise;
    const v = { ...ex.sweep, ...values };
    const runs = bad.length ? null : v.ranks.length * v.grains.length * v.modes.length * v.repeats;
    const full = ex.sweep.ranks.length * ex.sweep.grains.length * ex.sweep.modes.length * ex.sweep.repeats;
    const about = ex.sweep_expected_seconds
      ? ` The exercise's own sweep (${plural(full, "run")}) takes about ${Math.round(ex.sweep_expected_seconds / 60)} minutes.`
      : "";
    this.$("sweep-count").textContent =
      (runs === null ? "Fix the fields above to see how many runs this is." : `This sweep is ${plural(runs, "run")} (ranks x grain counts x modes x repeats), one after the other.`) + about;
  }

  async submit(ev) {
    ev.preventDefault();
    const $ = this.$;
    const { values, bad } = this.read();
    if (bad.length) {
      $("sweep-error").textContent = `Not sent: ${bad.map((f) => f.field.key).join(", ")} refused; the reasons are under each field.`;
      bad[0].input.focus();
      return;
    }
    const ex = this.exercise;
    const label =
      `${ex.id}: ranks ${values.ranks.join(" ")}; grains ${values.grains.join(" ")}; ` +
      `${MODE_WORDS(values.modes)}; ${plural(values.repeats, "repeat")}`;
    const body = { scene: ex.preset || {}, ...ex.sweep, ...values, label };
    $("sweep-error").textContent = "";
    $("sweep-submit").disabled = true;
    try {
      const sweep = await api.submitSweep(body);
      this.follow(sweep);
    } catch (e) {
      const errors = e.body?.errors || [];
      const elsewhere = [];
      for (const x of errors) {
        const f = this.fields.find((g) => g.name === x.field || g.field.key === x.field);
        if (f) f.show(x.message);
        else elsewhere.push(`${x.field === "-" ? "" : `${x.field}: `}${x.message}`);
      }
      $("sweep-error").textContent = `The server refused the sweep: ${e.message}${elsewhere.length ? `. ${elsewhere.join("; ")}` : ""}`;
    } finally {
      $("sweep-submit").disabled = false;
    }
  }

  stop() {
    if (this.timer) clearTimeout(this.timer);
    this.timer = null;
  }

  follow(sweep) {
    this.stop();
    const ex = this.exercise;
    const tick = async () => {
      try {
        const now = await api.sweepNow(sweep);
        if (this.exercise !== ex) return;
        this.render(now);
        if (now.status === "running") this.timer = setTimeout(tick, POLL_MS);
        else this.timer = null;
      } catch (e) {
        this.$("sweep-status").textContent = `Lost touch with the service (${e.message}); trying again.`;
        this.timer = setTimeout(tick, POLL_MS * 3);
      }
    };
    this.render(sweep);
    if (sweep.status === "running") this.timer = setTimeout(tick, POLL_MS);
  }

  async cancel() {
    if (!this.sweep) return;
    this.$("sweep-cancel").disabled = true;
    this.$("sweep-status").textContent = "Cancelling...";
    try {
      await api.cancelSweep(this.sweep);
    } catch (e) {
      this.$("sweep-status").textContent = `Could not cancel: ${e.message}`;
    }
  }

  render(sweep) {
    const $ = this.$;
    this.sweep = sweep;
    const running = sweep.status === "running";
    $("sweep-progress-box").hidden = false;
    $("sweep-name").textContent = `"${sweep.label.replace(/^[^:]*: /, "")}"`;
    const bar = $("sweep-progress");
    bar.value = sweep.progress;
    bar.setAttribute("aria-valuetext", `${sweep.runs_done} of ${sweep.runs_total} runs done`);
    const words = running
      ? `Running: ${sweep.runs_done} of ${sweep.runs_total} runs done.`
      : sweep.status === "succeeded"
        ? `Finished: ${sweep.message}.`
        : `The sweep ${sweep.status === "cancelled" ? "was cancelled" : "failed"}: ${sweep.message}.`;
    const status = $("sweep-status");
    if (status.textContent !== words) status.textContent = words;
    $("sweep-cancel").disabled = !running;
    $("sweep-cancel").hidden = !running;
    const table = sweep.table;
    if (!table || !table.rows.length) {
      $("sweep-result").hidden = true;
      return;
    }
    $("sweep-result").hidden = false;
    $("sweep-result-title").textContent = running ? "Timing table so far" : "Timing table";
    $("sweep-table").replaceChildren(timingTable(sweep, table));
    $("sweep-summary").replaceChildren(...summaryItems(table));
    // charts only change when a row does; redrawn each time is cheap enough
    const key = JSON.stringify(table.rows.map((r) => [r.speedup, r.efficiency]));
    if (key !== this.drawn) {
      this.drawn = key;
      $("sweep-charts").replaceChildren(...charts(sweep, table));
    }
    $("sweep-downloads").replaceChildren(...(running ? [el("li", { text: "The downloads come when the sweep has ended." })] : downloadItems(sweep)));
  }
}

function timingTable(sweep, table) {
  const cols = table.columns || {};
  const modes = new Set(table.rows.map((r) => r.mode));
  const head = [
    ["Mode", "mode"],
    ["Grains", "grains"],
    ["Ranks", "ranks"],
    ["Grains per rank", "grains_per_rank"],
    ["Wall time, median (s)", "wall_median_s"],
    ["Repeats: fastest, slowest (s)", "spread_pct"],
    ["Speedup", "speedup"],
    ["Efficiency", "efficiency"],
    ["Karp-Flatt", "karp_flatt"],
    ["Compute (s)", "compute_s"],
    ["Comm. (s)", "communication_s"],
    ["Comm. share (%)", "communication_pct"],
    ["Start-up (s)", "launch_s"],
    ["Note", "note"],
  ];
  const rows = table.rows.map((r) => {
    const notes = [];
    if (r.oversubscribed) notes.push(`oversubscribed: ${r.ranks} ranks on ${table.cores} cores`);
    if (r.shared) notes.push("another run shared the machine");
    if (r.busy) notes.push(`busy machine: ${r.busy}`);
    if (r.note) notes.push(r.note);
    const cells = [
      r.mode,
      String(r.grains),
      String(r.ranks),
      short(r.grains_per_rank),
      num(r.wall_median_s),
      r.wall_min_s === null ? "" : `${num(r.wall_min_s)}, ${num(r.wall_max_s)} (${r.spread_pct.toFixed(0)} %)`,
      r.speedup === null ? "" : r.speedup.toFixed(2),
      r.efficiency === null ? "" : r.efficiency.toFixed(2),
      r.karp_flatt === null ? "" : r.karp_flatt.toFixed(3),
      num(r.compute_s),
      num(r.communication_s),
      r.communication_pct === null ? "" : r.communication_pct.toFixed(0),
      r.launch_s === null || r.launch_s === undefined ? "" : num(r.launch_s),
      notes.join("; "),
    ];
    const shown = modes.size > 1 ? cells : cells.slice(1);
    const keys = modes.size > 1 ? 3 : 2; // the cells that name the point
    return el(
      "tr",
      {
        class: [r.oversubscribed ? "oversubscribed" : "", r.busy || r.note ? "suspect" : ""].join(" ").trim() || null,
        "data-ranks": r.ranks,
        "data-grains": r.grains,
      },
      ...shown.map((c, i) => (i < keys ? el("th", { scope: i === keys - 1 ? "row" : null, text: c }) : el("td", { text: c }))),
    );
  });
  const heads = modes.size > 1 ? head : head.slice(1);
  const repeats = sweep.request?.repeats;
  const caption =
    `Each row is the median over ${repeats ? plural(repeats, "repeat") : "the repeats"} of one point. ` +
    `This machine has ${plural(table.cores, "core")}: rows with more ranks than that are oversubscribed ` +
    "(shaded): their ranks take turns on the cores, so they cannot be faster. " +
    "Wall time is the engine's own (its timing.json); start-up is mpirun's launch and shut-down around it, left out of the speedups. " +
    "Rows whose numbers cannot be right, or that ran on a busy machine, say why in their note. " +
    "Speedup = T(1 rank) / T(ranks) for the same grains and mode" +
    (modes.size > 1 ? "." : `; every row in ${[...modes][0]} mode.`);
  const legend = el(
    "details",
    { class: "howto" },
    el("summary", { text: "What the columns mean" }),
    el("dl", { class: "columns" }, ...head.flatMap(([name, key]) => (cols[key] ? [el("dt", { text: name }), el("dd", { text: cols[key] })] : []))),
  );
  const failed = table.failed?.length
    ? el("p", { class: "error", text: `Runs that did not succeed, left out of the medians: ${table.failed.map((f) => `${f.grains} grains on ${plural(f.ranks, "rank")} (${f.mode}, repeat ${f.repeat + 1})`).join("; ")}.` })
    : "";
  return el(
    "div",
    {},
    el(
      "div",
      { class: "table-wrap" },
      el(
        "table",
        { class: "timing", id: "sweep-timing" },
        el("caption", { text: caption }),
        el("thead", {}, el("tr", {}, ...heads.map(([name, key]) => el("th", { scope: "col", title: cols[key] || "", text: name })))),
        el("tbody", {}, ...rows),
      ),
    ),
    failed,
    legend,
  );
}

function summaryItems(table) {
  const items = (table.summary || []).map((s) => el("li", { text: s }));
  return items.length ? items : [el("li", { text: "The table needs runs on one rank and on more ranks before it can say anything." })];
}

function series(table) {
  const out = new Map();
  for (const r of table.rows) {
    const key = `${r.grains} grains, ${r.mode}`;
    if (!out.has(key)) out.set(key, []);
    out.get(key).push(r);
  }
  return out;
}

function charts(sweep, table) {
  const pmax = Math.max(...table.rows.map((r) => r.ranks));
  const fits = new Map();
  for (const f of [...(table.fits || [])].reverse()) fits.set(`${f.grains} grains, ${f.mode}`, f); // "cores" wins
  const groups = series(table);
  const colours = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9"];
  const speed = [{ label: "ideal, S = p", x: [1, pmax], y: [1, pmax], colour: "#000000", dash: "6 3" }];
  const eff = [{ label: "ideal, E = 1", x: [1, pmax], y: [1, 1], colour: "#000000", dash: "6 3" }];
  let i = 0;
  const fitWords = [];
  for (const [key, rows] of groups) {
    const colour = colours[i++ % colours.length];
    const got = rows.filter((r) => r.speedup !== null);
    if (!got.length) continue;
    const point = (y) => ({
      label: key,
      x: got.map((r) => r.ranks),
      y: got.map((r) => r[y]),
      hollow: got.map((r) => r.oversubscribed),
      colour,
      dash: "",
      markers: true,
    });
    speed.push(point("speedup"));
    eff.push(point("efficiency"));
    const fit = fits.get(key);
    if (fit && pmax > 1) {
      const xs = Array.from({ length: 41 }, (_, k) => 1 + ((pmax - 1) * k) / 40);
      speed.push({
        label: `Amdahl fit, f = ${fit.f.toFixed(3)}`,
        x: xs,
        y: xs.map((p) => 1 / (1 - fit.f + fit.f / p)),
        colour,
        dash: "2 3",
      });
      const err = fit.f_stderr === null ? "" : ` +/- ${fit.f_stderr.toFixed(3)}`;
      fitWords.push(`${key}: f = ${fit.f.toFixed(3)}${err} (fitted on ranks ${fit.ranks_fitted})`);
    }
  }
  const over = table.rows.some((r) => r.oversubscribed);
  const name = `sweep-${sweep.id.slice(0, 8)}`;
  const common =
    `Markers: medians over the repeats of sweep ${sweep.id.slice(0, 8)}` +
    (over ? `; open markers: more ranks than the machine's ${table.cores} cores (oversubscribed)` : "") +
    ".";
  const speedPlot = linePlot({
    title: "Strong scaling: speedup against ranks",
    xlabel: "ranks p (MPI processes)",
    ylabel: "speedup S = T(1) / T(p) (-)",
    series: speed,
    caption: `${common} Dashed: ideal S = p. Dotted: Amdahl's law S = 1 / ((1 - f) + f / p) fitted by least squares${fitWords.length ? `: ${fitWords.join("; ")}` : " (needs runs on more than one rank)"}.`,
    yFromZero: true,
    xIntegers: true,
  });
  const effPlot = linePlot({
    title: "Parallel efficiency against ranks",
    xlabel: "ranks p (MPI processes)",
    ylabel: "efficiency E = S / p (-)",
    series: eff,
    caption: `${common} Dashed: ideal E = 1.`,
    yFromZero: true,
    xIntegers: true,
  });
  const out = [figure(speedPlot, `${name}-speedup.svg`, "sweep-speedup"), figure(effPlot, `${name}-efficiency.svg`, "sweep-efficiency")];
  const model = modelPlot(table);
  return model ? [...out, figure(model, `${name}-model.svg`, "sweep-model")] : out;
}

// The machine model fitted on the sweep (sedlab/scaling_model.py): its predicted seconds per
// step from 1 to 1e5 ranks for 1e4 to 1e9 grains, beside the measured runs, on log scales.
function modelPlot(table) {
  if (!table.models?.length) return null;
  const lg = (v) => Math.log10(v);
  const out = [];
  const words = [];
  const colours = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9"];
  for (const [m, model] of table.models.entries()) {
    const fit = model.fit;
    const dash = m === 0 ? "" : "6 3";
    for (const [k, s] of model.strong.entries()) {
      out.push({ label: `${fit.mode}, ${formatG(s.grains, 1)} grains (model)`, x: s.ranks.map(lg), y: s.step_s.map(lg), colour: colours[k % colours.length], dash });
    }
    for (const s of model.measured || []) {
      out.push({ label: `${fit.mode}, ${s.grains} grains (model, through the measured runs)`, x: s.ranks.map(lg), y: s.step_s.map(lg), colour: "#555555", dash: "2 3" });
    }
    const measured = model.checks.filter((c) => c.measured_step_s > 0);
    out.push({
      label: `${fit.mode}, measured runs (${[...new Set(measured.map((c) => c.grains))].join(", ")} grains)`,
      x: measured.map((c) => lg(c.ranks)),
      y: measured.map((c) => lg(c.measured_step_s)),
      colour: "#000000",
      line: false,
      markers: true,
    });
    const cross = model.strong
      .map((s) => (s.crossover_ranks ? `${formatG(s.grains, 1)} grains from ${formatG(s.crossover_ranks, 3)} ranks` : `${formatG(s.grains, 1)} grains not below 1e5 ranks`))
      .join("; ");
    const worst = Math.max(...model.checks.filter((c) => c.ratio).map((c) => Math.max(c.ratio, 1 / c.ratio)));
    words.push(
      `${fit.mode}: c = ${formatG(fit.c * 1e9, 3)} ns per grain-step, alpha = ${formatG(fit.alpha * 1e6, 3)} us per message, ` +
        `beta = ${formatG(fit.beta * 1e9, 3)} ns per byte, gamma = ${formatG(fit.gamma * 1e6, 3)} us per reduction stage, ` +
        `waits ${formatG(100 * fit.imbalance, 3)} % of the compute; within a factor ${worst.toFixed(2)} of each measured run; ` +
        `communication outweighs compute for ${cross}`,
    );
  }
  return linePlot({
    title: "Machine model: time per step against ranks",
    xlabel: "log10 of ranks p (MPI processes)",
    ylabel: "log10 of seconds per step (s)",
    series: out,
    caption:
      "Lines: the model T = c N/p + alpha m + beta b + gamma r log2 p + eps c N/p fitted on this sweep's " +
      "compute, transfer and waiting seconds and message counts; circles: the measured runs (compute plus " +
      `communication per step). ${words.join(". ")}.`,
  });
}

const figure = (svg, filename, id) => savableFigure(svg, filename, { id });
const download = (href, text) => el("a", { href, download: "", text });

function downloadItems(sweep) {
  const files = sweep.links.files;
  const items = Object.entries(FILE_WORDS)
    .filter(([n]) => files[n])
    .map(([n, words]) => el("li", {}, download(files[n], n), ` ${words}`));
  const figures = figureLinks(files, "Figures drawn by the server, for a report: ", download);
  return figures ? [...items, figures] : items;
}
