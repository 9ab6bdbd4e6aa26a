// An exercise's run history (its own runs, newest first) and the overlay of the ticked runs.
import { getKey } from "./fields.js";
import { el } from "./form.js";
import { linePlot } from "./plot.js";
import { plotFigure, trajectoryOf } from "./result.js";
import { $, FINISHED, STATUS_WORDS, state, valueText } from "./state.js";

// The runs of the exercise on show: each exercise keeps its own history.
function exerciseRuns() {
  return state.runs.filter((r) => r.exercise === state.exercise?.id);
}

// `open(run)` shows a finished run's result or follows one still going.
export function renderHistory(open) {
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
    const show = el("button", { type: "button", class: "secondary small", text: "Show" });
    show.setAttribute("aria-label", `Show run "${run.label}"`);
    show.addEventListener("click", () => open(run));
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
      el("td", {}, show),
    );
  });
  $("history-table").tBodies[0].replaceChildren(...rows);
}

export async function drawOverlay() {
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
