// Line plots drawn as self-contained SVG (title, labelled axes with units, legend, caption), so
// that a saved plot carries everything a report graph needs.
import { short } from "./format.js";

const NS = "http://www.w3.org/2000/svg";
// Okabe-Ito colours, told apart by colour-blind readers; dashes tell series apart in grey too.
const COLOURS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000"];
const DASHES = ["", "6 3", "2 3", "8 3 2 3", "4 4", "1 2", "10 4"];
// Viridis (perceptually even, readable in grey and by colour-blind readers) at nine stops.
const VIRIDIS = ["#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80", "#5ec962", "#addc30", "#fde725"];
const PLOT_H = 330;
const BAR_H = 46; // the colour bar under a plot coloured by a value: bar, ticks and label
const M = { left: 78, right: 16, top: 44, bottom: 52 };
let plotCount = 0;

function svgEl(tag, attrs = {}, text) {
  const node = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text !== undefined) node.textContent = text;
  return node;
}

function niceStep(span, count) {
  const raw = span / count;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const f = raw / mag;
  return (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10) * mag;
}

function range(values) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of values) {
    if (Number.isFinite(v)) {
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
  }
  if (lo === Infinity) return [0, 1];
  if (lo === hi) {
    const pad = Math.abs(lo) * 0.1 || 1;
    return [lo - pad, hi + pad];
  }
  return [lo, hi];
}

function ticks([lo, hi], count, integer = false) {
  const step = integer ? Math.max(1, Math.round(niceStep(hi - lo, count))) : niceStep(hi - lo, count);
  const out = [];
  for (let t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) {
    out.push(Math.abs(t) < step * 1e-9 ? 0 : t);
  }
  return { step, values: out, lo: Math.floor(lo / step) * step, hi: Math.ceil(hi / step) * step };
}

// Words wrapped to lines of about `width` characters.
function wrap(text, width) {
  const lines = [];
  let line = "";
  for (const word of text.split(/\s+/)) {
    if (line && line.length + word.length + 1 > width) {
      lines.push(line);
      line = word;
    } else line = line ? `${line} ${word}` : word;
  }
  if (line) lines.push(line);
  return lines;
}

// The colour of t in 0..1 on the viridis map.
export function viridis(t) {
  const u = Math.min(1, Math.max(0, Number.isFinite(t) ? t : 0)) * (VIRIDIS.length - 1);
  const k = Math.min(VIRIDIS.length - 2, Math.floor(u));
  const rgb = (hex) => [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16));
  const [a, b] = [rgb(VIRIDIS[k]), rgb(VIRIDIS[k + 1])];
  const mix = a.map((c, i) => Math.round(c + (b[i] - c) * (u - k)));
  return `#${mix.map((c) => c.toString(16).padStart(2, "0")).join("")}`;
}

// series: [{label, x: [...], y: [...]}]; returns an <svg> element. A series may also set its
// `colour` and `dash`, `line: false` (markers only), `markers: true` (a circle at each point) and
// `hollow: [...]` (true where that point's circle is drawn open, e.g. an oversubscribed run).
// On a narrow screen the plot is drawn narrower, so that its text stays readable. With
// `colourBy` ({label, values: one per series}) the series are coloured by their value on a
// colour bar, with no legend: the way to tell fifty grains apart by size.
export function linePlot({
  title,
  xlabel,
  ylabel,
  series,
  caption = "",
  yFromZero = false,
  xIntegers = false,
  colourBy = null,
}) {
  const id = `plot-${++plotCount}`;
  const W = window.innerWidth < 600 ? 420 : 640;
  const columns = W < 600 ? 1 : 2;
  const captionLines = wrap(caption, Math.round(W / 6.6));
  const legend = !colourBy && (series.length > 1 || (series.length === 1 && series[0].label));
  const legendRows = legend ? Math.ceil(series.length / columns) : 0;
  const H = PLOT_H + legendRows * 18 + (colourBy ? BAR_H : 0) + captionLines.length * 15 + 10;
  const svg = svgEl("svg", {
    xmlns: NS,
    viewBox: `0 0 ${W} ${H}`,
    role: "img",
    "aria-labelledby": `${id}-title ${id}-desc`,
    "font-family": "system-ui, sans-serif",
    class: "plot",
  });
  svg.append(svgEl("title", { id: `${id}-title` }, title));
  svg.append(svgEl("desc", { id: `${id}-desc` }, `${xlabel} against ${ylabel}. ${caption}`));
  svg.append(svgEl("rect", { x: 0, y: 0, width: W, height: H, fill: "#ffffff" }));

  const xr = ticks(range(series.flatMap((s) => s.x)), W < 600 ? 4 : 6, xIntegers);
  const yData = range(series.flatMap((s) => s.y));
  const yr = ticks(yFromZero ? [Math.min(0, yData[0]), yData[1]] : yData, 5);
  const px = (v) => M.left + ((v - xr.lo) / (xr.hi - xr.lo)) * (W - M.left - M.right);
  const py = (v) => PLOT_H - M.bottom - ((v - yr.lo) / (yr.hi - yr.lo)) * (PLOT_H - M.top - M.bottom);

  svg.append(
    svgEl("text", { x: W / 2, y: 24, "text-anchor": "middle", "font-size": 17, "font-weight": 600 }, title),
  );
  const grid = svgEl("g", { stroke: "#dddddd", "stroke-width": 1 });
  const labels = svgEl("g", { "font-size": 12, fill: "#222222" });
  for (const t of xr.values) {
    grid.append(svgEl("line", { x1: px(t), x2: px(t), y1: py(yr.lo), y2: py(yr.hi) }));
    labels.append(svgEl("text", { x: px(t), y: py(yr.lo) + 17, "text-anchor": "middle" }, short(t)));
  }
  for (const t of yr.values) {
    grid.append(svgEl("line", { x1: px(xr.lo), x2: px(xr.hi), y1: py(t), y2: py(t) }));
    labels.append(svgEl("text", { x: px(xr.lo) - 6, y: py(t) + 4, "text-anchor": "end" }, short(t)));
  }
  svg.append(grid, labels);
  svg.append(
    svgEl("rect", {
      x: px(xr.lo),
      y: py(yr.hi),
      width: px(xr.hi) - px(xr.lo),
      height: py(yr.lo) - py(yr.hi),
      fill: "none",
      stroke: "#444444",
    }),
  );
  svg.append(
    svgEl("text", { x: (px(xr.lo) + px(xr.hi)) / 2, y: PLOT_H - 12, "text-anchor": "middle", "font-size": 14 }, xlabel),
  );
  const yMid = (py(yr.lo) + py(yr.hi)) / 2;
  svg.append(
    svgEl(
      "text",
      { x: 16, y: yMid, "text-anchor": "middle", "font-size": 14, transform: `rotate(-90 16 ${yMid})` },
      ylabel,
    ),
  );

  const scale = colourBy ? range(colourBy.values) : null;
  const colourOf = (s, i) =>
    s.colour ||
    (colourBy ? viridis((colourBy.values[i] - scale[0]) / (scale[1] - scale[0])) : COLOURS[i % COLOURS.length]);
  const dashOf = (s, i) => (colourBy ? "" : (s.dash ?? DASHES[i % DASHES.length]));
  series.forEach((s, i) => {
    const points = s.x.map((x, k) => `${px(x).toFixed(1)},${py(s.y[k]).toFixed(1)}`).join(" ");
    if (s.line !== false) {
      svg.append(
        svgEl("polyline", {
          points,
          fill: "none",
          stroke: colourOf(s, i),
          "stroke-width": 2,
          "stroke-dasharray": dashOf(s, i),
          "stroke-linejoin": "round",
          "data-series": s.label || "",
        }),
      );
    }
    if (s.markers) {
      const dots = svgEl("g", { "data-markers": s.label || "" });
      s.x.forEach((x, k) => {
        const open = Boolean(s.hollow?.[k]);
        dots.append(
          svgEl("circle", {
            cx: px(x).toFixed(1),
            cy: py(s.y[k]).toFixed(1),
            r: 4.5,
            fill: open ? "#ffffff" : colourOf(s, i),
            stroke: colourOf(s, i),
            "stroke-width": 2,
            class: open ? "hollow" : "filled",
          }),
        );
      });
      svg.append(dots);
    }
  });

  let y = PLOT_H + 4;
  if (legend) {
    series.forEach((s, i) => {
      const x = M.left + (i % columns) * 280;
      const row = PLOT_H + 4 + Math.floor(i / columns) * 18;
      const colour = colourOf(s, i);
      if (s.line !== false) {
        svg.append(
          svgEl("line", {
            x1: x,
            x2: x + 28,
            y1: row,
            y2: row,
            stroke: colour,
            "stroke-width": 2.5,
            "stroke-dasharray": dashOf(s, i),
          }),
        );
      }
      if (s.markers) svg.append(svgEl("circle", { cx: x + 14, cy: row, r: 4.5, fill: colour }));
      svg.append(svgEl("text", { x: x + 34, y: row + 4, "font-size": 12.5 }, s.label || `series ${i + 1}`));
    });
    y += legendRows * 18;
  }
  if (colourBy) {
    colourBar(svg, id, colourBy.label, scale, M.left, y + 4, W - M.left - M.right);
    y += BAR_H;
  }
  captionLines.forEach((line, k) => {
    svg.append(svgEl("text", { x: M.left - 60, y: y + 12 + k * 15, "font-size": 12, fill: "#333333" }, line));
  });
  return svg;
}

// A horizontal colour bar from lo to hi with ticks and its label, at (x, y), `width` wide.
function colourBar(svg, id, label, [lo, hi], x, y, width) {
  const gradient = svgEl("linearGradient", { id: `${id}-bar`, x1: 0, x2: 1, y1: 0, y2: 0 });
  VIRIDIS.forEach((c, k) => {
    gradient.append(svgEl("stop", { offset: `${(100 * k) / (VIRIDIS.length - 1)}%`, "stop-color": c }));
  });
  const defs = svgEl("defs");
  defs.append(gradient);
  svg.append(defs);
  const bar = svgEl("g", { class: "colour-bar", "data-label": label });
  bar.append(svgEl("rect", { x, y, width, height: 10, fill: `url(#${id}-bar)`, stroke: "#444444" }));
  const t = ticks([lo, hi], 5);
  const at = (v) => x + ((v - lo) / (hi - lo)) * width;
  for (const v of t.values) {
    bar.append(svgEl("line", { x1: at(v), x2: at(v), y1: y + 10, y2: y + 14, stroke: "#444444" }));
    bar.append(svgEl("text", { x: at(v), y: y + 25, "text-anchor": "middle", "font-size": 11 }, short(v)));
  }
  bar.append(svgEl("text", { x: x + width / 2, y: y + 39, "text-anchor": "middle", "font-size": 12.5 }, label));
  svg.append(bar);
}

// A colour bar alone, for a picture drawn elsewhere (the 3D view): an <svg> `width` wide.
export function colourKey(label, values, width = 640) {
  const svg = svgEl("svg", {
    xmlns: NS,
    viewBox: `0 0 ${width} ${BAR_H}`,
    width,
    height: BAR_H,
    role: "img",
    "aria-label": `colour bar: ${label}`,
  });
  colourBar(svg, `key${++plotCount}`, label, range(values), 20, 2, width - 40);
  return svg;
}

// What tells many grains apart by colour: their diameter where sizes differ, else their density,
// else (for plots, where a line needs some colour) their number; null where `few` or fewer.
export function grainColours(data, few = 7) {
  if (data.ids.length <= few) return null;
  const varies = (values) => values.some((v) => v !== values[0]);
  if (varies(data.diameter)) return { label: "grain diameter d (m)", values: data.diameter };
  if (varies(data.density)) return { label: "grain density rho_s (kg/m^3)", values: data.density };
  return { label: "grain number", values: data.ids };
}

// Offers the plot as an .svg file.
export function saveSvg(svg, filename) {
  const text = new XMLSerializer().serializeToString(svg);
  const url = URL.createObjectURL(new Blob([text], { type: "image/svg+xml" }));
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

// A plot in a <figure> with its "Save this plot (SVG)" button.
export function savableFigure(svg, filename, attrs = {}) {
  const save = document.createElement("button");
  Object.assign(save, { type: "button", className: "secondary small", textContent: "Save this plot (SVG)" });
  save.addEventListener("click", () => saveSvg(svg, filename));
  const figure = document.createElement("figure");
  figure.className = "plot-figure";
  for (const [k, v] of Object.entries(attrs)) figure.setAttribute(k, v);
  figure.append(svg, save);
  return figure;
}

// "Figures: a.svg, a.png, ..." for the download list: the names under figures/ of `files`.
export function figureLinks(files, lead, link) {
  const names = Object.keys(files).filter((n) => n.startsWith("figures/"));
  if (!names.length) return null;
  const li = document.createElement("li");
  li.append(lead, ...names.flatMap((n, i) => [i ? ", " : "", link(files[n], n.slice(8))]));
  return li;
}
