// The one client of the service: the fetch wrapper (the session cookie and the CSRF header on
// every change, or an instructor's bearer token; JSON in and out, ApiError with the service's
// detail) and a function for each /api/... call the lab page makes. The report page
// (report.js) uses request(), the raw Response, for its downloads. The routes are described in
// web/README.md.

export class ApiError extends Error {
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

let bearer = ""; // an instructor token typed on the report page, in place of the session cookie

export function useBearer(token) {
  bearer = token || "";
}

// One request as fetch answers it (the caller reads r.ok, r.json(), r.blob()).
export function request(path, options = {}) {
  const headers = { ...(options.headers || {}) };
  if (bearer) headers.Authorization = `Bearer ${bearer}`;
  else if ((options.method || "GET").toUpperCase() !== "GET") headers["X-CSRF-Token"] = csrfToken();
  return fetch(path, { credentials: "same-origin", ...options, headers });
}

export async function api(path, options = {}) {
  const init = { ...options };
  if (init.body !== undefined) {
    init.headers = { ...(init.headers || {}), "Content-Type": "application/json" };
    init.body = JSON.stringify(init.body);
  }
  const r = await request(path, init);
  let body = null;
  try {
    body = await r.json();
  } catch {
    body = null;
  }
  if (!r.ok) throw new ApiError(r.status, body);
  return body;
}

const post = (path, body) => api(path, { method: "POST", body });
const remove = (path) => api(path, { method: "DELETE" });

// session
export const whoAmI = () => api("/api/session");
export const signIn = (course, login, password) => post("/api/session", { course, login, password });
export const signInWithCode = (course, login, code, password) =>
  post("/api/session/code", { course, login, code, password });
export const signOut = () => remove("/api/session");

// the engine's parameters, the exercises (from the URL the page names), the model view
export const schema = () => api("/api/schema");
export const exercisesAt = (url) => api(url);
export const model = () => api("/api/model");
export const modelFile = (name) => api(`/api/model/files/${encodeURIComponent(name)}`);

// runs: a run's own links (self, events, cancel) come with it
export const submitRun = (body) => post("/api/runs", body);
export const runs = () => api("/api/runs");
export const runNow = (run) => api(run.links.self);
export const cancelRun = (run) => remove(run.links.cancel);
export const runEvents = (run) => new EventSource(run.links.events);
export const trajectory = (runId) => api(`/api/runs/${runId}/trajectory`);
export const frames = (runId) => api(`/api/runs/${runId}/frames`);

// timing sweeps
export const submitSweep = (body) => post("/api/sweeps", body);
export const sweeps = () => api("/api/sweeps");
export const sweepNow = (sweep) => api(sweep.links.self);
export const cancelSweep = (sweep) => remove(sweep.links.cancel);
