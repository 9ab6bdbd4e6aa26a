// A finished run's result: what the engine said, the fixes after a blow-up, the plots, the
// preview, the 3D view, the timing line and the downloads.
import * as api from "./api.js";
import { formatG, short } from "./format.js";
import { figureLinks, grainColours, linePlot, savableFigure } from "./plot.js";
import { el } from "./form.js";
import { Preview } from "./preview.js";
import { $, STATUS_WORDS, state, valueText } from "./state.js";
import { View3D } from "./view3d.js";

const DOWNLOAD_WORDS = {
  "vtk.zip": "VTK series for ParaView (.pvd and one .vtp per frame)",
  "csv.zip": "CSV series for ParaView (trajectory.K.csv, one per frame)",
  "particles.h5": "HDF5 file written by the engine (all frames)",
  "timing.json": "timing of the run (JSON)",
  "timing.csv": "timing of the run (CSV, one row per rank)",
};

export async function trajectoryOf(run) {
  if (!state.trajectories.has(run.id)) {
    state.trajectories.set(run.id, await api.trajectory(run.id));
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

export const plotFigure = (svg, filename) => savableFigure(svg, filename);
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
export let view3d = null;

export async function showResult(run) {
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
  if ($("view3d").open) view3d.open(run);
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
