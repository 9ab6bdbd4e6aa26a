// What the lab page's parts share: the state, the element lookup, run statuses in words, and
// a parameter's value written with its unit from the engine's schema.
import { short } from "./format.js";
import { valueWords } from "./fields.js";

export const $ = (id) => document.getElementById(id);
export const FINISHED = new Set(["succeeded", "failed", "cancelled", "timed_out", "lost"]);
export const STATUS_WORDS = {
  queued: "waiting for a free core",
  running: "running",
  succeeded: "finished",
  failed: "failed",
  cancelled: "cancelled",
  timed_out: "stopped at its time limit",
  lost: "lost when the service restarted",
};

export const state = {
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

export function unitOf(key) {
  const [section, name] = key.split(".");
  return state.schema?.properties?.[section]?.properties?.[name]?.["x-unit"] || "";
}

export function valueText(key, value) {
  return valueWords(value, unitOf(key), short);
}
