// Talking to the XC Ski Lab server. The token lives in sessionStorage (gone when the tab closes) and
// only ever travels in the Authorization header — never in a URL, so it cannot leak into logs or
// history. That is why server-sent events are read with fetch + a stream reader instead of
// EventSource, and downloads go through fetch + a Blob URL instead of a plain link.

const TOKEN_KEY = "xcski.token";
const ME_KEY = "xcski.me";
export const API = "/api/v1";

export class ApiError extends Error {
  constructor(status, message, code) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

export function currentUser() {
  const raw = sessionStorage.getItem(ME_KEY);
  return raw ? JSON.parse(raw) : null;
}

export function canWrite() {
  const me = currentUser();
  return Boolean(me && (me.coach.role === "admin" || me.coach.role === "coach"));
}

function saveSession(tok, me) {
  sessionStorage.setItem(TOKEN_KEY, tok);
  sessionStorage.setItem(ME_KEY, JSON.stringify(me));
}

export function forgetSession() {
  sessionStorage.removeItem(TOKEN_KEY);
  sessionStorage.removeItem(ME_KEY);
}

let onUnauthorized = () => {};

/**
 * The server refused token `used`. Forget the session only if that is still our token: a slow
 * answer to a request sent before a new sign-in must not sign the coach out again.
 */
function expired(used) {
  if (used && used === token()) {
    forgetSession();
    onUnauthorized();
  }
}
/** Called when the server says the token is no longer valid (expired, revoked). */
export function setUnauthorizedHandler(fn) {
  onUnauthorized = fn;
}

function authHeaders(extra = {}) {
  const tok = token();
  return tok ? { ...extra, Authorization: `Bearer ${tok}` } : extra;
}

/** Turn a server error body into a sentence a coach understands. */
function explain(status, body) {
  let detail = body && body.detail;
  if (Array.isArray(detail)) {
    // FastAPI validation errors: [{loc, msg}] → "mass_kg: Input should be greater than 15".
    detail = detail.map((d) => `${(d.loc || []).filter((p) => p !== "body").join(".")}: ${d.msg}`).join("; ");
  }
  if (typeof detail !== "string" || !detail) detail = null;
  switch (status) {
    case 401: return detail && detail.startsWith("wrong") ? "Wrong email or password." : "Your sign-in has expired. Please sign in again.";
    case 403: return "Your account can look at everything but not change anything (viewer).";
    case 404: return detail ? `Not found: ${detail}. It may have been deleted.` : "This page or item does not exist (it may have been deleted).";
    case 413: return detail ? `File too large: ${detail}.` : "The file is larger than the server accepts.";
    case 429: return detail ? `${detail[0].toUpperCase()}${detail.slice(1)}.` : "Too many attempts; wait a few minutes.";
    case 500: case 502: case 503: case 504:
      return "The server had a problem with this request. Try again in a moment; if it keeps happening, tell your sport scientist.";
    default: return detail ? `${detail[0].toUpperCase()}${detail.slice(1)}` : `The server refused the request (HTTP ${status}).`;
  }
}

const OFFLINE = "The XC Ski Lab server cannot be reached. Check that it is running and that this device is on its network.";

/** JSON request. Returns parsed JSON (or null for 204); throws ApiError with a coach-readable message. */
export async function api(method, path, body, { query } = {}) {
  let url = path.startsWith("/") ? path : `${API}/${path}`;
  if (query) {
    const qs = new URLSearchParams();
    for (const [k, v] of Object.entries(query)) if (v !== undefined && v !== null && v !== "") qs.set(k, v);
    const s = qs.toString();
    if (s) url += `?${s}`;
  }
  const used = token();
  const init = { method, headers: authHeaders({ Accept: "application/json" }) };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(url, init);
  } catch {
    throw new ApiError(0, OFFLINE, "offline");
  }
  if (res.status === 204) return null;
  let data = null;
  const text = await res.text();
  try { data = text ? JSON.parse(text) : null; } catch { data = null; }
  if (!res.ok) {
    if (res.status === 401 && !url.endsWith("/auth/login")) expired(used);
    throw new ApiError(res.status, explain(res.status, data), data && data.code);
  }
  return data;
}

export const get = (path, query) => api("GET", path, undefined, { query });

/** A plain-text answer (a job's technical log). */
export async function getText(path) {
  const used = token();
  let res;
  try {
    res = await fetch(`${API}/${path}`, { headers: authHeaders({ Accept: "text/plain" }) });
  } catch {
    throw new ApiError(0, OFFLINE, "offline");
  }
  const text = await res.text();
  if (!res.ok) {
    if (res.status === 401) expired(used);
    let data = null;
    try { data = JSON.parse(text); } catch { data = null; }
    throw new ApiError(res.status, explain(res.status, data), data && data.code);
  }
  return text;
}
export const post = (path, body) => api("POST", path, body ?? {});
export const patch = (path, body) => api("PATCH", path, body);
export const del = (path, query) => api("DELETE", path, undefined, { query });

export async function signIn(email, password) {
  const out = await api("POST", "auth/login", { email, password });
  // The server may answer the sign-in a moment before its database has the new token (it commits
  // after the response is sent). Wait until the token is accepted, briefly, so the first page
  // does not bounce the coach back to this form with "sign-in expired".
  for (let attempt = 0; attempt < 20; attempt += 1) {
    const res = await fetch(`${API}/auth/me`, { headers: { Authorization: `Bearer ${out.token}` } }).catch(() => null);
    if (res && res.ok) break;
    if (res && res.status !== 401) break;
    await new Promise((r) => setTimeout(r, 150));
  }
  saveSession(out.token, { coach: out.coach, team: out.team });
  return out;
}

export async function signOut() {
  try {
    if (token()) await api("POST", "auth/logout", {});
  } finally {
    forgetSession();
  }
}

/** Refresh who we are (role changes, team name) from the server. */
export async function refreshMe() {
  const me = await get("auth/me");
  sessionStorage.setItem(ME_KEY, JSON.stringify(me));
  return me;
}

/**
 * Upload one file with XMLHttpRequest (fetch has no upload progress).
 * onProgress(fraction) as bytes leave the browser. Resolves {status, body}; never throws for HTTP errors.
 */
export function uploadFile(sessionId, file, fields, onProgress) {
  return new Promise((resolve) => {
    const xhr = new XMLHttpRequest();
    xhr.open("POST", `${API}/sessions/${sessionId}/trials`);
    const tok = token();
    if (tok) xhr.setRequestHeader("Authorization", `Bearer ${tok}`);
    const used = tok;
    xhr.setRequestHeader("Accept", "application/json");
    xhr.upload.addEventListener("progress", (ev) => {
      if (ev.lengthComputable && ev.total > 0) onProgress(ev.loaded / ev.total);
    });
    xhr.addEventListener("load", () => {
      let body = null;
      try { body = JSON.parse(xhr.responseText); } catch { body = null; }
      if (xhr.status >= 400) {
        if (xhr.status === 401) expired(used);
        // 422 from the importer already names the file and where it broke: show it as it is.
        const message = xhr.status === 422 && body && typeof body.detail === "string"
          ? body.detail : explain(xhr.status, body);
        resolve({ status: xhr.status, error: message, body });
      } else {
        onProgress(1);
        resolve({ status: xhr.status, body });
      }
    });
    xhr.addEventListener("error", () => resolve({ status: 0, error: OFFLINE }));
    xhr.addEventListener("abort", () => resolve({ status: 0, error: "Upload cancelled." }));
    const form = new FormData();
    for (const [k, v] of Object.entries(fields || {})) if (v) form.append(k, v);
    form.append("file", file, file.name);
    xhr.send(form);
  });
}

/**
 * Follow a job's server-sent events until it ends. onUpdate(job) for every progress event.
 * Resolves with the final job. The stream is re-opened if the connection drops (tunnel Wi-Fi).
 */
export async function followJob(jobId, onUpdate, signal) {
  const terminal = new Set(["succeeded", "failed", "cancelled"]);
  let last = null;
  const used = token();
  for (let attempt = 0; attempt < 1000 && !(signal && signal.aborted); attempt += 1) {
    try {
      const res = await fetch(`${API}/jobs/${jobId}/events`, {
        headers: authHeaders({ Accept: "text/event-stream" }),
        signal,
      });
      if (!res.ok) {
        if (res.status === 401) expired(used);
        let data = null;
        try { data = await res.json(); } catch { data = null; }
        throw new ApiError(res.status, explain(res.status, data));
      }
      const reader = res.body.getReader();
      const decoder = new TextDecoder();
      let buffer = "";
      for (;;) {
        const { value, done } = await reader.read();
        if (done) break;
        buffer += decoder.decode(value, { stream: true });
        // Events are separated by a blank line (SSE spec); lines start with "event:" or "data:".
        let cut;
        while ((cut = buffer.search(/\r?\n\r?\n/)) >= 0) {
          const block = buffer.slice(0, cut);
          buffer = buffer.slice(cut).replace(/^\r?\n\r?\n/, "");
          let event = "message";
          const data = [];
          for (const line of block.split(/\r?\n/)) {
            if (line.startsWith(":")) continue; // keep-alive comment
            if (line.startsWith("event:")) event = line.slice(6).trim();
            else if (line.startsWith("data:")) data.push(line.slice(5).replace(/^ /, ""));
          }
          if (!data.length) continue;
          if (event === "gone") throw new ApiError(404, "This job no longer exists.");
          const job = JSON.parse(data.join("\n"));
          last = job;
          onUpdate(job);
          if (event === "end" || terminal.has(job.status)) return job;
        }
      }
    } catch (err) {
      if (err.name === "AbortError") return last;
      if (err instanceof ApiError && err.status !== 0 && err.status < 500) throw err;
    }
    if (last && terminal.has(last.status)) return last;
    // The stream dropped before the job ended: ask once directly, then listen again.
    await new Promise((r) => setTimeout(r, Math.min(5000, 500 * (attempt + 1))));
    try {
      const job = await get(`jobs/${jobId}`);
      last = job;
      onUpdate(job);
      if (terminal.has(job.status)) return job;
    } catch (err) {
      if (err.status && err.status < 500) throw err;
    }
  }
  return last;
}

/** Filename from a Content-Disposition header (RFC 6266, both forms). */
function dispositionName(header) {
  if (!header) return null;
  const star = /filename\*\s*=\s*UTF-8''([^;]+)/i.exec(header);
  if (star) { try { return decodeURIComponent(star[1].trim()); } catch { /* fall through */ } }
  const plain = /filename\s*=\s*"?([^";]+)"?/i.exec(header);
  return plain ? plain[1].trim() : null;
}

/** Save a Blob as a file via a temporary object URL. */
export function saveBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  a.rel = "noopener";
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

/** Download a server file with the token in the header. Throws ApiError on failure. */
export async function download(path, fallbackName, query) {
  let url = `${API}/${path}`;
  if (query) url += `?${new URLSearchParams(query)}`;
  const used = token();
  let res;
  try {
    res = await fetch(url, { headers: authHeaders() });
  } catch {
    throw new ApiError(0, OFFLINE, "offline");
  }
  if (!res.ok) {
    let data = null;
    try { data = await res.json(); } catch { data = null; }
    if (res.status === 401) expired(used);
    throw new ApiError(res.status, explain(res.status, data), data && data.code);
  }
  const blob = await res.blob();
  const name = dispositionName(res.headers.get("Content-Disposition")) || fallbackName;
  saveBlob(blob, name);
  return { name, size: blob.size };
}

/** Raw bytes of a server file (e.g. the .npz result arrays). */
export async function fetchBytes(path) {
  let res;
  try {
    res = await fetch(`${API}/${path}`, { headers: authHeaders() });
  } catch {
    throw new ApiError(0, OFFLINE, "offline");
  }
  if (!res.ok) {
    let data = null;
    try { data = await res.json(); } catch { data = null; }
    throw new ApiError(res.status, explain(res.status, data), data && data.code);
  }
  return new Uint8Array(await res.arrayBuffer());
}
