// @ts-check
// REST client: bearer token (sessionStorage), a per-tab client id, and the server's 4xx reason.

const TOKEN_KEY = "parkour.token";
const CLIENT_KEY = "parkour.clientId";

export class ApiError extends Error {
  constructor(status, detail, body = null) {
    super(detail);
    this.status = status;
    this.detail = detail;
    this.body = body; // the parsed answer: FastAPI's `detail` list names the field and bound
  }
}

/** The client id the server sees as `<id>@<host>`; one per browser tab. */
export function clientId() {
  let id = sessionStorage.getItem(CLIENT_KEY);
  if (!id) {
    id = `op-${Math.random().toString(36).slice(2, 10)}`;
    sessionStorage.setItem(CLIENT_KEY, id);
  }
  return id;
}

export function getToken() {
  return sessionStorage.getItem(TOKEN_KEY) || "";
}

export function setToken(token) {
  if (token) sessionStorage.setItem(TOKEN_KEY, token);
  else sessionStorage.removeItem(TOKEN_KEY);
}

/** Turn FastAPI's `detail` (a string, or a list of pydantic errors) into one readable line. */
export function detailText(body, status) {
  const detail = body && body.detail;
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    return detail
      .map((d) => `${(d.loc || []).filter((p) => p !== "body").join(".")}: ${d.msg}`)
      .join("; ");
  }
  return `HTTP ${status}`;
}

/**
 * fetch JSON; throws ApiError(status, reason) on any non-2xx answer.
 * @param {string} method
 * @param {string} path
 * @param {unknown} [body] sent as JSON when given
 * @param {{ signal?: AbortSignal }} [opts]
 */
export async function api(method, path, body, { signal } = {}) {
  const headers = { "X-Client-Id": clientId() };
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  let res;
  try {
    res = await fetch(path, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
      keepalive: method !== "GET",
      signal,
    });
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, `server unreachable (${err.message})`);
  }
  const text = await res.text();
  let data = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = text;
  }
  if (!res.ok) throw new ApiError(res.status, detailText(data, res.status), data);
  return data;
}

export const get = (path, opts) => api("GET", path, undefined, opts);

/** GET a text body (e.g. a CSV); throws ApiError on a non-2xx answer; honours `signal`. */
export async function getText(path, signal) {
  const res = await fetch(path, { headers: { "X-Client-Id": clientId() }, signal });
  const text = await res.text();
  if (!res.ok) {
    let data = null;
    try {
      data = JSON.parse(text);
    } catch {
      data = text;
    }
    throw new ApiError(res.status, detailText(data, res.status), data);
  }
  return text;
}
export const post = (path, body = {}) => api("POST", path, body);
export const put = (path, body) => api("PUT", path, body);
export const del = (path) => api("DELETE", path);

let schema = null;

/** The server's OpenAPI document (bounds and request fields), fetched once per page. */
export function openapi() {
  schema ??= get("/openapi.json").catch((err) => {
    schema = null;
    throw err;
  });
  return schema;
}
