// The studio's JSON API: every algorithm runs on the server; the browser renders and edits.

export class ApiError extends Error {
  constructor(
    public status: number,
    message: string,
  ) {
    super(message);
  }
}

async function check(r: Response): Promise<Response> {
  if (!r.ok) {
    let message = `${r.status} ${r.statusText}`;
    try {
      const body = await r.json();
      if (body && typeof body.error === "string") message = body.error;
    } catch {
      /* not JSON: keep the status line */
    }
    throw new ApiError(r.status, message);
  }
  return r;
}

// The version (ETag) of each edited document as last read or saved: a PUT names it in If-Match,
// so an edit made from a version that has since changed (another tab, an undo) is refused (409)
// instead of silently replacing it.
const versions = new Map<string, string>();

function remember(url: string, r: Response): void {
  const tag = r.headers.get("ETag");
  if (tag) versions.set(url, tag);
}

export async function getJSON<T>(url: string): Promise<T> {
  const r = await check(await fetch(url));
  remember(url, r);
  return r.json() as Promise<T>;
}

export async function sendJSON<T>(method: string, url: string, body?: unknown): Promise<T> {
  const headers: Record<string, string> = body === undefined ? {} : { "Content-Type": "application/json" };
  const version = versions.get(url);
  if (method === "PUT" && version) headers["If-Match"] = version;
  const r = await fetch(url, {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  // A 409 keeps the old version: every edit from it is refused until the document is read again
  // (a reload), never saved over the newer one.
  await check(r);
  if (method === "PUT") remember(url, r);
  else if (r.headers.get("ETag")) {
    // An undo or redo answers the version it restored, for the document it names.
    const doc = url.replace(/\/(undo|redo)$/, "");
    remember(doc, r);
  }
  return r.json() as Promise<T>;
}

export async function getBytes(url: string): Promise<{ data: ArrayBuffer; headers: Headers }> {
  const r = await check(await fetch(url));
  return { data: await r.arrayBuffer(), headers: r.headers };
}

function bytes(b64: string): ArrayBuffer {
  const bin = atob(b64);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out.buffer;
}

export const f32 = (b64: string): Float32Array<ArrayBuffer> => new Float32Array(bytes(b64));
export const u32 = (b64: string): Uint32Array<ArrayBuffer> => new Uint32Array(bytes(b64));

export interface JobState {
  id: string;
  kind: string;
  status: "running" | "done" | "failed";
  lines: string[];
  failed: Record<string, string>;
  result: Record<string, unknown>;
  seconds: number;
}

const jobListeners: ((busy: boolean, line: string | null) => void)[] = [];
export const onJob = (f: (busy: boolean, line: string | null) => void): void => {
  jobListeners.push(f);
};

/** Follow a background job over server-sent events; resolves with its final state. */
export function followJob(id: string, onLine: (line: string) => void): Promise<JobState> {
  return new Promise((resolve) => {
    jobListeners.forEach((f) => f(true, null));
    const source = new EventSource(`/api/jobs/${id}/events`);
    source.onmessage = (ev) => {
      const line = JSON.parse(ev.data).line as string;
      onLine(line);
      jobListeners.forEach((f) => f(true, line));
    };
    source.addEventListener("end", (ev) => {
      source.close();
      const state = JSON.parse((ev as MessageEvent).data) as JobState;
      jobListeners.forEach((f) => f(false, state.status));
      resolve(state);
    });
    source.onerror = () => {
      // The stream broke (server restarted?): fall back to asking for the job's state.
      source.close();
      getJSON<JobState>(`/api/jobs/${id}`).then((state) => {
        jobListeners.forEach((f) => f(false, state.status));
        resolve(state);
      });
    };
  });
}

export function toast(message: string, kind: "error" | "info" = "error"): void {
  const el = document.getElementById("toast");
  if (!el) return;
  el.textContent = message;
  el.className = kind === "info" ? "info" : "";
  el.style.display = "block";
  window.clearTimeout((el as unknown as { timer?: number }).timer);
  (el as unknown as { timer?: number }).timer = window.setTimeout(() => (el.style.display = "none"), 5000);
}

/** Runs ``f``; an error is shown to the user rather than lost in the console. */
export async function guarded<T>(f: () => Promise<T>): Promise<T | undefined> {
  try {
    return await f();
  } catch (err) {
    toast(err instanceof Error ? err.message : String(err));
    return undefined;
  }
}

export function el<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  attrs: Record<string, string> = {},
  ...children: (Node | string)[]
): HTMLElementTagNameMap[K] {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") node.className = v;
    else node.setAttribute(k, v);
  }
  for (const c of children) node.append(c);
  return node;
}

export interface ProjectDoc {
  subject: string;
  neutral: string;
  expressions: Record<string, { photos: Record<string, { path: string; azimuth_deg?: number }> }>;
  built: Record<string, string[]>;
  subject_ready: boolean;
}

export const DRAG_TYPE = "application/x-facesynth-expression";
