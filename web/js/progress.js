// A run's live progress: the bar, step and simulated time, time left, the queue, cancel.
import * as api from "./api.js";
import { short } from "./format.js";
import { $, FINISHED, state } from "./state.js";

const POLL_MS = 700;
const STATUS_SENTENCES = {
  queued: "The run is waiting for a free core.",
  running: "The run is running.",
  succeeded: "The run finished.",
  failed: "The run failed.",
  cancelled: "The run was cancelled.",
  timed_out: "The run was stopped at its time limit.",
  lost: "The run was lost when the service restarted.",
};

export function stopFollowing() {
  state.follow?.stop();
  state.follow = null;
}

// Follows a run by its event stream (or by asking every POLL_MS); `onEnd(run)` once it ends.
export function follow(run, onEnd) {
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
    onEnd(finalRun);
  };
  const poll = () => {
    const timer = setInterval(async () => {
      try {
        const now = await api.runNow(run);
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
  const events = api.runEvents(run);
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

export function showProgress(p) {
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

export async function cancelFollowed() {
  if (!state.run) return;
  $("cancel").disabled = true;
  $("progress-status").textContent = "Cancelling...";
  try {
    await api.cancelRun(state.run);
  } catch (e) {
    $("progress-status").textContent = `Could not cancel: ${e.message}`;
  }
}
