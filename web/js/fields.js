// Form fields made from the engine's schema (`sedsim --schema`) and an exercise's field list,
// and the checks of a typed value, worded as the engine words them (engine/src/scene_load.c;
// the range text from params.c).
import { engineJson, formatG, quoted } from "./format.js";

const NUMBER_TEXT = /^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$/;

// What the form needs to know of one parameter: all of it read from the schema, except the
// exercise's label, note and narrower range.
export function fieldSpec(schema, exField) {
  const [section, name] = exField.key.split(".");
  const prop = schema.properties?.[section]?.properties?.[name];
  if (!prop) return null;
  const spec = {
    key: exField.key,
    label: exField.label || exField.key,
    note: exField.note || "",
    source: exField.source || "", // where the exercise's range comes from (ranges.json)
    unit: prop["x-unit"] || "",
    help: prop.description || "",
    default: prop.default,
    distribution: false,
  };
  const numberBranch = (prop.oneOf || []).find((b) => b.type === "number");
  const objectBranch = (prop.oneOf || []).find((b) => b.type === "object");
  const limits = numberBranch || prop;
  if (numberBranch || prop.type === "number" || prop.type === "integer") {
    Object.assign(spec, {
      kind: "number",
      integer: prop.type === "integer",
      distribution: Boolean(numberBranch),
      min: limits.minimum,
      max: limits.maximum,
    });
    if (objectBranch) {
      // a number or {"distribution": kind, mean, std, min, max}: the parts' limits and kinds
      const parts = objectBranch.properties || {};
      spec.kinds = parts.distribution?.enum || [];
      // the exercise asks for the sub-form of a distribution, else one number is typed
      spec.subform = Boolean(exField.distribution);
    }
  } else if (prop.type === "boolean") {
    spec.kind = "boolean";
  } else if (Array.isArray(prop.enum)) {
    // An exercise may offer fewer choices than the engine has (its `choices`, from ranges.json).
    const offered = Array.isArray(exField.choices) ? prop.enum.filter((c) => exField.choices.includes(c)) : [];
    Object.assign(spec, { kind: "choice", choices: offered.length ? offered : prop.enum });
  } else if (prop.type === "array" && prop.items?.type === "number") {
    const n = prop.minItems || 3;
    Object.assign(spec, {
      kind: "vector",
      min: prop.items.minimum,
      max: prop.items.maximum,
      components: exField.components || Array.from({ length: n }, (_, i) => `${name}[${i}]`),
    });
  } else {
    return null; // lists of grains and other shapes are not typed into a form
  }
  // An exercise may narrow a range, never widen it.
  if (spec.kind === "number" || spec.kind === "vector") {
    spec.emin = Math.max(spec.min, exField.min ?? spec.min);
    spec.emax = Math.min(spec.max, exField.max ?? spec.max);
  }
  return spec;
}

function withUnit(text, unit) {
  return unit ? `${text} ${unit}` : text;
}

// "1e-06 to 0.1 m", as the engine's range_text writes it.
export function allowedText(spec, lo = spec.min, hi = spec.max) {
  return withUnit(`${formatG(lo)} to ${formatG(hi)}`, spec.unit);
}

export function describeLimits(spec) {
  const parts = [];
  if (spec.default !== undefined) {
    parts.push(`default ${withUnit(engineJson(spec.default), spec.kind === "choice" ? "" : spec.unit)}`);
  }
  if (spec.kind === "number" || spec.kind === "vector") {
    const narrowed = spec.emin !== spec.min || spec.emax !== spec.max;
    const each = spec.kind === "vector" ? "each component " : "";
    parts.push(
      narrowed
        ? `${each}allowed here ${allowedText(spec, spec.emin, spec.emax)} (engine: ${allowedText(spec)})`
        : `${each}allowed ${allowedText(spec)}`,
    );
  } else if (spec.kind === "choice") {
    parts.push(`one of ${spec.choices.join(", ")}`);
  }
  return parts.join("; ");
}

function parseNumber(text) {
  const t = String(text).trim();
  return NUMBER_TEXT.test(t) ? Number(t) : t;
}

function narrowedMessage(spec, got, value) {
  if (value >= spec.emin && value <= spec.emax) return "";
  return (
    `value ${withUnit(got, spec.unit)} is outside this exercise's range; allowed ` +
    `${allowedText(spec, spec.emin, spec.emax)} (the engine allows ${allowedText(spec)})`
  );
}

// The value to send and, when it would be refused, the reason: {value, message}.
// `raw` is the typed text (number), a list of texts (vector), a name (choice) or a boolean.
export function checkValue(spec, raw) {
  if (spec.kind === "boolean") return { value: Boolean(raw), message: "" };
  if (spec.kind === "choice") {
    const ok = spec.choices.includes(raw);
    const message = ok
      ? ""
      : `value ${quoted(raw)} is not allowed; allowed ${spec.choices.join(" | ")}`;
    return { value: raw, message };
  }
  if (spec.kind === "vector") {
    const value = raw.map(parseNumber);
    const bad = value.findIndex(
      (v) => typeof v !== "number" || !Number.isFinite(v) || v < spec.min || v > spec.max,
    );
    if (bad >= 0) {
      const message = `component ${bad} of ${quoted(value)} is not a number in ${allowedText(spec)}`;
      return { value, message, component: bad };
    }
    const narrow = value.findIndex((v) => v < spec.emin || v > spec.emax);
    const message =
      narrow < 0
        ? ""
        : `component ${narrow} of ${quoted(value)} is outside this exercise's range; allowed ` +
          `${allowedText(spec, spec.emin, spec.emax)} (the engine allows ${allowedText(spec)})`;
    return { value, message, component: narrow < 0 ? undefined : narrow };
  }
  if (spec.distribution && typeof raw === "object") return checkDistribution(spec, raw);
  const value = parseNumber(raw);
  const got = quoted(value);
  const isNumber = typeof value === "number" && Number.isFinite(value);
  if (spec.distribution) {
    if (!isNumber) {
      const message = `expected a number (${spec.unit}) or {"distribution": "uniform|normal|lognormal", ...}`;
      return { value, message };
    }
    if (value < spec.min || value > spec.max) {
      const message =
        `value ${got} is out of range or not a number; allowed ` +
        `${formatG(spec.min)} to ${formatG(spec.max)} ${spec.unit} (${spec.help})`;
      return { value, message };
    }
    return { value, message: narrowedMessage(spec, got, value) };
  }
  if (!isNumber) {
    const what = spec.integer ? "a whole number" : "a number";
    const message = `expected ${what} (${spec.unit || "dimensionless"}), got ${got}; allowed ${allowedText(spec)}`;
    return { value, message };
  }
  if (spec.integer && !Number.isInteger(value)) {
    return { value, message: `expected a whole number, got ${got}; allowed ${allowedText(spec)}` };
  }
  if (value < spec.min || value > spec.max) {
    const message = `value ${got} ${spec.unit} is out of range; allowed ${allowedText(spec)} (${spec.help})`;
    return { value, message };
  }
  return { value, message: narrowedMessage(spec, got, value) };
}

// A value in words with its unit: a number, a vector "[0, 0.05, 0.001] m" or a distribution
// "lognormal, mean 0.0005, std 0.0002, 0.000125 to 0.002 m"; `num` writes the numbers.
export function valueWords(value, unit, num = engineJson) {
  const n = (v) => (typeof v === "number" ? num(v) : String(v));
  const withU = (text) => (unit ? `${text} ${unit}` : text);
  if (value !== null && typeof value === "object" && !Array.isArray(value)) {
    const spread = value.mean !== undefined ? `, mean ${n(value.mean)}, std ${n(value.std)}` : "";
    return withU(`${value.distribution}${spread}, ${n(value.min)} to ${n(value.max)}`);
  }
  return withU(Array.isArray(value) ? `[${value.map(n).join(", ")}]` : n(value));
}

// The parts a distribution of each kind sends (uniform needs no mean or spread).
export function distributionParts(kind) {
  return kind === "uniform" ? ["min", "max"] : ["mean", "std", "min", "max"];
}

// A distribution typed into its sub-form: `raw` is {distribution, mean, std, min, max} of
// texts. The engine's checks (store_distribution in engine/src/scene_load.c) in its words; the
// refused part is named as `component`.
function checkDistribution(spec, raw) {
  const kind = raw.distribution;
  const value = { distribution: kind };
  if (!spec.kinds.includes(kind)) {
    const message = `distribution ${quoted(kind)} is not allowed; allowed ${spec.kinds.join(" | ")}`;
    return { value, message, component: "distribution" };
  }
  for (const part of distributionParts(kind)) value[part] = parseNumber(raw[part] ?? "");
  for (const part of distributionParts(kind)) {
    const v = value[part];
    const lo = part === "std" ? 0 : spec.min;
    if (typeof v !== "number" || !Number.isFinite(v) || v < lo || v > spec.max) {
      const message =
        `${part} ${quoted(v)} is out of range or not a number; allowed ` +
        `${formatG(lo)} to ${formatG(spec.max)} ${spec.unit} (${spec.help})`;
      return { value, message, component: part };
    }
  }
  const mean = kind === "uniform" ? 0.5 * (value.min + value.max) : value.mean;
  if (!(value.min <= mean && mean <= value.max && value.min < value.max)) {
    const message =
      `needs min < max and min <= mean <= max (got min ${formatG(value.min)}, ` +
      `mean ${formatG(mean)}, max ${formatG(value.max)} ${spec.unit})`;
    return { value, message, component: value.min < value.max ? "mean" : "max" };
  }
  // the exercise's narrower range holds for every size the distribution can draw
  for (const part of ["min", "max"]) {
    const message = narrowedMessage(spec, quoted(value[part]), value[part]);
    if (message) return { value, message: `${part}: ${message}`, component: part };
  }
  return { value, message: "" };
}

// Reading and writing dotted keys of a nested scene.
export function getKey(scene, key) {
  return key.split(".").reduce((node, part) => (node == null ? undefined : node[part]), scene);
}

export function setKey(scene, key, value) {
  const parts = key.split(".");
  let node = scene;
  for (const part of parts.slice(0, -1)) {
    if (typeof node[part] !== "object" || node[part] === null) node[part] = {};
    node = node[part];
  }
  node[parts.at(-1)] = value;
}
