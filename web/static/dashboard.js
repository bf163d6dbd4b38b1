// node_modules/openapi-fetch/dist/index.mjs
var PATH_PARAM_RE = /\{[^{}]+\}/g;
var supportsRequestInitExt = () => {
  return typeof process === "object" && Number.parseInt(process?.versions?.node?.substring(0, 2)) >= 18 && process.versions.undici;
};
function randomID() {
  return Math.random().toString(36).slice(2, 11);
}
function createClient(clientOptions) {
  let {
    baseUrl = "",
    Request: CustomRequest = globalThis.Request,
    fetch: baseFetch = globalThis.fetch,
    querySerializer: globalQuerySerializer,
    bodySerializer: globalBodySerializer,
    pathSerializer: globalPathSerializer,
    headers: baseHeaders,
    requestInitExt = void 0,
    ...baseOptions
  } = { ...clientOptions };
  requestInitExt = supportsRequestInitExt() ? requestInitExt : void 0;
  baseUrl = removeTrailingSlash(baseUrl);
  const globalMiddlewares = [];
  async function coreFetch(schemaPath, fetchOptions) {
    const {
      baseUrl: localBaseUrl,
      fetch: fetch2 = baseFetch,
      Request = CustomRequest,
      headers,
      params = {},
      parseAs = "json",
      querySerializer: requestQuerySerializer,
      bodySerializer = globalBodySerializer ?? defaultBodySerializer,
      pathSerializer: requestPathSerializer,
      body,
      middleware: requestMiddlewares = [],
      ...init
    } = fetchOptions || {};
    let finalBaseUrl = baseUrl;
    if (localBaseUrl) {
      finalBaseUrl = removeTrailingSlash(localBaseUrl) ?? baseUrl;
    }
    let querySerializer = typeof globalQuerySerializer === "function" ? globalQuerySerializer : createQuerySerializer(globalQuerySerializer);
    if (requestQuerySerializer) {
      querySerializer = typeof requestQuerySerializer === "function" ? requestQuerySerializer : createQuerySerializer({
        ...typeof globalQuerySerializer === "object" ? globalQuerySerializer : {},
        ...requestQuerySerializer
      });
    }
    const pathSerializer = requestPathSerializer || globalPathSerializer || defaultPathSerializer;
    const serializedBody = body === void 0 ? void 0 : bodySerializer(
      body,
      // Note: we declare mergeHeaders() both here and below because it’s a bit of a chicken-or-egg situation:
      // bodySerializer() needs all headers so we aren’t dropping ones set by the user, however,
      // the result of this ALSO sets the lowest-priority content-type header. So we re-merge below,
      // setting the content-type at the very beginning to be overwritten.
      // Lastly, based on the way headers work, it’s not a simple “present-or-not” check becauase null intentionally un-sets headers.
      mergeHeaders(baseHeaders, headers, params.header)
    );
    const finalHeaders = mergeHeaders(
      // with no body, we should not to set Content-Type
      serializedBody === void 0 || // if serialized body is FormData; browser will correctly set Content-Type & boundary expression
      serializedBody instanceof FormData ? {} : {
        "Content-Type": "application/json"
      },
      baseHeaders,
      headers,
      params.header
    );
    const finalMiddlewares = [...globalMiddlewares, ...requestMiddlewares];
    const requestInit = {
      redirect: "follow",
      ...baseOptions,
      ...init,
      body: serializedBody,
      headers: finalHeaders
    };
    let id;
    let options;
    let request = new Request(
      createFinalURL(schemaPath, { baseUrl: finalBaseUrl, params, querySerializer, pathSerializer }),
      requestInit
    );
    let response;
    for (const key in init) {
      if (!(key in request)) {
        request[key] = init[key];
      }
    }
    if (finalMiddlewares.length) {
      id = randomID();
      options = Object.freeze({
        baseUrl: finalBaseUrl,
        fetch: fetch2,
        parseAs,
        querySerializer,
        bodySerializer,
        pathSerializer
      });
      for (const m of finalMiddlewares) {
        if (m && typeof m === "object" && typeof m.onRequest === "function") {
          const result = await m.onRequest({
            request,
            schemaPath,
            params,
            options,
            id
          });
          if (result) {
            if (result instanceof Request) {
              request = result;
            } else if (result instanceof Response) {
              response = result;
              break;
            } else {
              throw new Error("onRequest: must return new Request() or Response() when modifying the request");
            }
          }
        }
      }
    }
    if (!response) {
      try {
        response = await fetch2(request, requestInitExt);
      } catch (error2) {
        let errorAfterMiddleware = error2;
        if (finalMiddlewares.length) {
          for (let i = finalMiddlewares.length - 1; i >= 0; i--) {
            const m = finalMiddlewares[i];
            if (m && typeof m === "object" && typeof m.onError === "function") {
              const result = await m.onError({
                request,
                error: errorAfterMiddleware,
                schemaPath,
                params,
                options,
                id
              });
              if (result) {
                if (result instanceof Response) {
                  errorAfterMiddleware = void 0;
                  response = result;
                  break;
                }
                if (result instanceof Error) {
                  errorAfterMiddleware = result;
                  continue;
                }
                throw new Error("onError: must return new Response() or instance of Error");
              }
            }
          }
        }
        if (errorAfterMiddleware) {
          throw errorAfterMiddleware;
        }
      }
      if (finalMiddlewares.length) {
        for (let i = finalMiddlewares.length - 1; i >= 0; i--) {
          const m = finalMiddlewares[i];
          if (m && typeof m === "object" && typeof m.onResponse === "function") {
            const result = await m.onResponse({
              request,
              response,
              schemaPath,
              params,
              options,
              id
            });
            if (result) {
              if (!(result instanceof Response)) {
                throw new Error("onResponse: must return new Response() when modifying the response");
              }
              response = result;
            }
          }
        }
      }
    }
    const contentLength = response.headers.get("Content-Length");
    if (response.status === 204 || request.method === "HEAD" || contentLength === "0" && !response.headers.get("Transfer-Encoding")?.includes("chunked")) {
      return response.ok ? { data: void 0, response } : { error: void 0, response };
    }
    if (response.ok) {
      const getResponseData = async () => {
        if (parseAs === "stream") {
          return response.body;
        }
        if (parseAs === "json" && !contentLength) {
          const raw = await response.text();
          return raw ? JSON.parse(raw) : void 0;
        }
        return await response[parseAs]();
      };
      return { data: await getResponseData(), response };
    }
    let error = await response.text();
    try {
      error = JSON.parse(error);
    } catch {
    }
    return { error, response };
  }
  return {
    request(method, url, init) {
      return coreFetch(url, { ...init, method: method.toUpperCase() });
    },
    /** Call a GET endpoint */
    GET(url, init) {
      return coreFetch(url, { ...init, method: "GET" });
    },
    /** Call a PUT endpoint */
    PUT(url, init) {
      return coreFetch(url, { ...init, method: "PUT" });
    },
    /** Call a POST endpoint */
    POST(url, init) {
      return coreFetch(url, { ...init, method: "POST" });
    },
    /** Call a DELETE endpoint */
    DELETE(url, init) {
      return coreFetch(url, { ...init, method: "DELETE" });
    },
    /** Call a OPTIONS endpoint */
    OPTIONS(url, init) {
      return coreFetch(url, { ...init, method: "OPTIONS" });
    },
    /** Call a HEAD endpoint */
    HEAD(url, init) {
      return coreFetch(url, { ...init, method: "HEAD" });
    },
    /** Call a PATCH endpoint */
    PATCH(url, init) {
      return coreFetch(url, { ...init, method: "PATCH" });
    },
    /** Call a TRACE endpoint */
    TRACE(url, init) {
      return coreFetch(url, { ...init, method: "TRACE" });
    },
    /** Register middleware */
    use(...middleware) {
      for (const m of middleware) {
        if (!m) {
          continue;
        }
        if (typeof m !== "object" || !("onRequest" in m || "onResponse" in m || "onError" in m)) {
          throw new Error("Middleware must be an object with one of `onRequest()`, `onResponse() or `onError()`");
        }
        globalMiddlewares.push(m);
      }
    },
    /** Unregister middleware */
    eject(...middleware) {
      for (const m of middleware) {
        const i = globalMiddlewares.indexOf(m);
        if (i !== -1) {
          globalMiddlewares.splice(i, 1);
        }
      }
    }
  };
}
function serializePrimitiveParam(name, value, options) {
  if (value === void 0 || value === null) {
    return "";
  }
  if (typeof value === "object") {
    throw new Error(
      "Deeply-nested arrays/objects aren’t supported. Provide your own `querySerializer()` to handle these."
    );
  }
  return `${name}=${options?.allowReserved === true ? value : encodeURIComponent(value)}`;
}
function serializeObjectParam(name, value, options) {
  if (!value || typeof value !== "object") {
    return "";
  }
  const values = [];
  const joiner = {
    simple: ",",
    label: ".",
    matrix: ";"
  }[options.style] || "&";
  if (options.style !== "deepObject" && options.explode === false) {
    for (const k in value) {
      values.push(k, options.allowReserved === true ? value[k] : encodeURIComponent(value[k]));
    }
    const final2 = values.join(",");
    switch (options.style) {
      case "form": {
        return `${name}=${final2}`;
      }
      case "label": {
        return `.${final2}`;
      }
      case "matrix": {
        return `;${name}=${final2}`;
      }
      default: {
        return final2;
      }
    }
  }
  for (const k in value) {
    const finalName = options.style === "deepObject" ? `${name}[${k}]` : k;
    values.push(serializePrimitiveParam(finalName, value[k], options));
  }
  const final = values.join(joiner);
  return options.style === "label" || options.style === "matrix" ? `${joiner}${final}` : final;
}
function serializeArrayParam(name, value, options) {
  if (!Array.isArray(value)) {
    return "";
  }
  if (options.explode === false) {
    const joiner2 = { form: ",", spaceDelimited: "%20", pipeDelimited: "|" }[options.style] || ",";
    const final = (options.allowReserved === true ? value : value.map((v) => encodeURIComponent(v))).join(joiner2);
    switch (options.style) {
      case "simple": {
        return final;
      }
      case "label": {
        return `.${final}`;
      }
      case "matrix": {
        return `;${name}=${final}`;
      }
      // case "spaceDelimited":
      // case "pipeDelimited":
      default: {
        return `${name}=${final}`;
      }
    }
  }
  const joiner = { simple: ",", label: ".", matrix: ";" }[options.style] || "&";
  const values = [];
  for (const v of value) {
    if (options.style === "simple" || options.style === "label") {
      values.push(options.allowReserved === true ? v : encodeURIComponent(v));
    } else {
      values.push(serializePrimitiveParam(name, v, options));
    }
  }
  return options.style === "label" || options.style === "matrix" ? `${joiner}${values.join(joiner)}` : values.join(joiner);
}
function createQuerySerializer(options) {
  return function querySerializer(queryParams) {
    const search = [];
    if (queryParams && typeof queryParams === "object") {
      for (const name in queryParams) {
        const value = queryParams[name];
        if (value === void 0 || value === null) {
          continue;
        }
        if (Array.isArray(value)) {
          if (value.length === 0) {
            continue;
          }
          search.push(
            serializeArrayParam(name, value, {
              style: "form",
              explode: true,
              ...options?.array,
              allowReserved: options?.allowReserved || false
            })
          );
          continue;
        }
        if (typeof value === "object") {
          search.push(
            serializeObjectParam(name, value, {
              style: "deepObject",
              explode: true,
              ...options?.object,
              allowReserved: options?.allowReserved || false
            })
          );
          continue;
        }
        search.push(serializePrimitiveParam(name, value, options));
      }
    }
    return search.join("&");
  };
}
function defaultPathSerializer(pathname, pathParams) {
  let nextURL = pathname;
  for (const match of pathname.match(PATH_PARAM_RE) ?? []) {
    let name = match.substring(1, match.length - 1);
    let explode = false;
    let style = "simple";
    if (name.endsWith("*")) {
      explode = true;
      name = name.substring(0, name.length - 1);
    }
    if (name.startsWith(".")) {
      style = "label";
      name = name.substring(1);
    } else if (name.startsWith(";")) {
      style = "matrix";
      name = name.substring(1);
    }
    if (!pathParams || pathParams[name] === void 0 || pathParams[name] === null) {
      continue;
    }
    const value = pathParams[name];
    if (Array.isArray(value)) {
      nextURL = nextURL.replace(match, serializeArrayParam(name, value, { style, explode }));
      continue;
    }
    if (typeof value === "object") {
      nextURL = nextURL.replace(match, serializeObjectParam(name, value, { style, explode }));
      continue;
    }
    if (style === "matrix") {
      nextURL = nextURL.replace(match, `;${serializePrimitiveParam(name, value)}`);
      continue;
    }
    nextURL = nextURL.replace(match, style === "label" ? `.${encodeURIComponent(value)}` : encodeURIComponent(value));
  }
  return nextURL;
}
function defaultBodySerializer(body, headers) {
  if (body instanceof FormData) {
    return body;
  }
  if (headers) {
    const contentType = headers.get instanceof Function ? headers.get("Content-Type") ?? headers.get("content-type") : headers["Content-Type"] ?? headers["content-type"];
    if (contentType === "application/x-www-form-urlencoded") {
      return new URLSearchParams(body).toString();
    }
  }
  return JSON.stringify(body);
}
function createFinalURL(pathname, options) {
  let finalURL = `${options.baseUrl}${pathname}`;
  if (options.params?.path) {
    finalURL = options.pathSerializer(finalURL, options.params.path);
  }
  let search = options.querySerializer(options.params.query ?? {});
  if (search.startsWith("?")) {
    search = search.substring(1);
  }
  if (search) {
    finalURL += `?${search}`;
  }
  return finalURL;
}
function mergeHeaders(...allHeaders) {
  const finalHeaders = new Headers();
  for (const h of allHeaders) {
    if (!h || typeof h !== "object") {
      continue;
    }
    const iterator = h instanceof Headers ? h.entries() : Object.entries(h);
    for (const [k, v] of iterator) {
      if (v === null) {
        finalHeaders.delete(k);
      } else if (Array.isArray(v)) {
        for (const v2 of v) {
          finalHeaders.append(k, v2);
        }
      } else if (v !== void 0) {
        finalHeaders.set(k, v);
      }
    }
  }
  return finalHeaders;
}
function removeTrailingSlash(url) {
  if (url.endsWith("/")) {
    return url.substring(0, url.length - 1);
  }
  return url;
}

// src/main.ts
var KEY_STORAGE = "railwim.apiKey";
var POLL_MS = 1e3;
var SHOWN = 50;
var MAX_PAGES = 20;
function apiKey() {
  return sessionStorage.getItem(KEY_STORAGE) ?? "";
}
function authHeaders() {
  const key = apiKey();
  return key ? { Authorization: `Bearer ${key}` } : {};
}
var withKey = {
  onRequest({ request }) {
    const key = apiKey();
    if (key) request.headers.set("Authorization", `Bearer ${key}`);
    return request;
  }
};
var api = createClient({ baseUrl: window.location.origin });
api.use(withKey);
function problemText(error, status) {
  const p = error;
  if (p && typeof p === "object" && typeof p.detail === "string") {
    const field = p.field ? ` (${p.field})` : "";
    return `${status} ${p.title ?? ""}: ${p.detail}${field}`;
  }
  return `${status} ${typeof error === "string" ? error : "request failed"}`;
}
var ApiFailure = class extends Error {
  constructor(message, status) {
    super(message);
    this.status = status;
  }
};
function ok(r) {
  if (r.data === void 0 || r.error !== void 0) {
    throw new ApiFailure(problemText(r.error, r.response.status), r.response.status);
  }
  return r.data;
}
function $(id) {
  const e = document.getElementById(id);
  if (!e) throw new Error(`#${id} missing from the page`);
  return e;
}
function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}
function td(text, cls = "") {
  return el("td", cls ? { class: cls } : {}, text);
}
function tbody(tableId) {
  const t = $(tableId).querySelector("tbody");
  if (!t) throw new Error(`#${tableId} has no tbody`);
  return t;
}
function emptyRow(body, text) {
  const cols = body.parentElement?.querySelectorAll("thead th").length ?? 1;
  body.replaceChildren(el("tr", {}, el("td", { class: "empty", colspan: String(cols) }, text)));
}
var kN = (n) => (n / 1e3).toFixed(1);
var tonnes = (n) => n == null ? "—" : (n / 9806.65).toFixed(2);
var shortId = (id) => id.length > 14 ? `${id.slice(0, 12)}…` : id;
var when = (t) => t ? t.replace("T", " ").replace(/\.\d+Z$/, "Z") : "";
function kvTable(rows) {
  return el(
    "table",
    { class: "kv" },
    el("tbody", {}, ...rows.map(([k, v]) => el("tr", {}, el("th", {}, k), td(v))))
  );
}
function gridTable(head, rows, rowClass) {
  return el(
    "table",
    {},
    el("thead", {}, el("tr", {}, ...head.map((h) => el("th", {}, h)))),
    el(
      "tbody",
      {},
      ...rows.map((r, i) => {
        const tr = el("tr", {}, ...r.map((c) => td(c)));
        const cls = rowClass?.(i);
        if (cls) tr.className = cls;
        return tr;
      })
    )
  );
}
function numbered(positions) {
  const ps = [...new Set(positions)].sort((a, b) => a - b).map((p) => p + 1);
  const runs = [];
  for (let i = 0; i < ps.length; ) {
    let j = i;
    while (j + 1 < ps.length && ps[j + 1] === (ps[j] ?? 0) + 1) j++;
    runs.push(j > i ? `${ps[i]}–${ps[j]}` : String(ps[i]));
    i = j + 1;
  }
  return runs.join(", ");
}
function readWarning(w) {
  return {
    key: `code:${w.code}`,
    message: w.message,
    vehicles: w.vehicles ?? [],
    axles: w.axles ?? [],
    pairs: w.pairs ?? []
  };
}
var concernsText = (c) => [
  ["vehicle", "vehicles", c.vehicles],
  ["axle", "axles", c.axles],
  ["pair", "pairs", c.pairs]
].filter(([, , ps]) => ps.length > 0).map(([one, many, ps]) => `${new Set(ps).size === 1 ? one : many} ${numbered(ps)}`).join("; ");
function warningList(ws) {
  if (ws.length === 0) return el("span", { class: "warnings-none" }, "none");
  const groups = /* @__PURE__ */ new Map();
  for (const w of ws) {
    const r = readWarning(w);
    const byMessage = groups.get(r.key) ?? /* @__PURE__ */ new Map();
    groups.set(r.key, byMessage);
    const c = byMessage.get(r.message) ?? { vehicles: [], axles: [], pairs: [] };
    byMessage.set(r.message, c);
    c.vehicles.push(...r.vehicles);
    c.axles.push(...r.axles);
    c.pairs.push(...r.pairs);
  }
  const line = (message, c) => {
    const what = concernsText(c);
    return what ? `${message} — ${what}` : message;
  };
  return el(
    "ul",
    { class: "warnings" },
    ...[...groups.entries()].map(([key, byMessage]) => {
      const items = [...byMessage.entries()];
      const li = el("li", { "data-key": key });
      const first = items[0];
      if (items.length === 1 && first) li.append(line(first[0], first[1]));
      else li.append(key.replace(/^code:/, ""), el("ul", {}, ...items.map(([m, c]) => el("li", {}, line(m, c)))));
      return li;
    })
  );
}
function say(text, error = false) {
  const m = $("message");
  m.textContent = text;
  m.className = error ? "message error" : "message";
  m.hidden = text === "";
}
var jobs = [];
var studies = [];
var sites = [];
var selected = null;
var pollTimer;
var plotUrl = null;
var plottedStatus = "";
var active = (j) => j.status === "queued" || j.status === "running";
async function allPages(get) {
  const out = [];
  let cursor;
  for (let i = 0; i < MAX_PAGES; i++) {
    const page = await get(cursor);
    out.push(...page.items);
    if (!page.next_cursor) break;
    cursor = page.next_cursor;
  }
  return out;
}
async function loadHealth() {
  const h = ok(await api.GET("/health"));
  $("health").textContent = `${h.status} · v${h.version} · ${h.workers} worker(s) · queue ${h.queue.queued} queued, ${h.queue.running} running`;
}
async function loadSites() {
  sites = await allPages(
    async (cursor) => ok(await api.GET("/v1/sites", { params: { query: { limit: 500, cursor } } }))
  );
  const body = tbody("sites");
  if (sites.length === 0) emptyRow(body, "No sites yet.");
  else
    body.replaceChildren(
      ...sites.map(
        (s) => clickable(el(
          "tr",
          { "data-id": s.id },
          idCell("site", s.id),
          td(s.name),
          td(s.track_class != null ? String(s.track_class) : "—", "num"),
          td(s.layout?.rails === "both" ? `${s.layout.pairs} × 2 rails` : String(s.layout?.pairs ?? 6), "num"),
          td(String(s.sample_rate_hz ?? 5e3), "num"),
          td(s.measured_profile ? "yes" : "no")
        ), "site", s.id)
      )
    );
  const filter = $("filter-site");
  const keep = filter.value;
  filter.replaceChildren(
    el("option", { value: "" }, "all sites"),
    el("option", { value: "-" }, "none (default site)"),
    ...sites.map((s) => el("option", { value: s.id }, s.name))
  );
  filter.value = keep === "" || keep === "-" || sites.some((s) => s.id === keep) ? keep : "";
  for (const sel of document.querySelectorAll("select.site-select")) {
    const keep2 = sel.value;
    sel.replaceChildren(
      el("option", { value: "" }, "none (default site)"),
      ...sites.map((s) => el("option", { value: s.id }, s.name))
    );
    sel.value = sites.some((s) => s.id === keep2) ? keep2 : "";
  }
}
async function loadVehicles() {
  const list = ok(await api.GET("/v1/vehicles", { params: { query: { limit: 500 } } }));
  for (const id of ["cal-vehicle", "study-vehicle"]) {
    const sel = $(id);
    const keep = sel.value;
    sel.replaceChildren(...list.items.map((v) => el("option", { value: v.id }, v.preset ? v.name : `${v.name} (${v.id})`)));
    sel.value = list.items.some((v) => v.id === keep) ? keep : list.items.find((v) => v.id === "freight-wagon")?.id ?? "";
  }
}
function speedText(r) {
  if (r.speeds_mps && r.speeds_mps.length > 0) {
    return `${r.speeds_mps[0]}–${r.speeds_mps[r.speeds_mps.length - 1]} (${r.speeds_mps.length})`;
  }
  return r.speed_mps != null ? String(r.speed_mps) : "";
}
function progressCell(j) {
  const { done, total } = j.progress;
  const pct2 = total > 0 ? Math.floor(100 * done / total) : 0;
  const bar = el("progress", { max: String(Math.max(total, 1)), value: String(done) });
  const text = el("span", { class: "progress-text", "data-percent": String(pct2) }, `${done}/${total} (${pct2} %)`);
  return el("td", { class: "progress" }, bar, text);
}
function drawJobs(table, kind, all, empty, cells) {
  const body = tbody(table);
  const shown = all.slice(-SHOWN).reverse();
  if (shown.length === 0) {
    emptyRow(body, empty);
    return;
  }
  body.replaceChildren(
    ...shown.map((j) => {
      const tr = el(
        "tr",
        { "data-id": j.id, "data-status": j.status },
        idCell(kind, j.id),
        ...cells(j),
        td(j.status, `status-${j.status}`),
        progressCell(j),
        td(when(j.created_at))
      );
      return clickable(tr, kind, j.id);
    })
  );
}
function drawCalibrations() {
  drawJobs("calibrations", "calibration", jobs, "No calibrations yet: submit one below.", (j) => [
    td(j.request.vehicle),
    td(j.request.method),
    td(String(j.request.track_class), "num"),
    td(speedText(j.request), "num"),
    td(String(j.request.profiles), "num")
  ]);
}
async function loadCalibrations() {
  jobs = await allPages(
    async (cursor) => ok(await api.GET("/v1/calibrations", { params: { query: { limit: 500, cursor } } }))
  );
  drawCalibrations();
  pollWhileActive();
}
function studyText(r) {
  if (r.kind === "sensitivity") {
    return `${r.trains.join(", ")}; classes ${r.track_classes.join(", ")}; ${r.speeds_mps.length} speeds`;
  }
  const vehicle = typeof r.vehicle === "string" ? r.vehicle : r.vehicle.name;
  return `${vehicle}, class ${r.track_class}; up to ${r.max_pairs} pairs in ${r.max_cribs} cribs`;
}
function drawStudies() {
  drawJobs("studies", "study", studies, "No studies yet: submit a layout study below, or any study with POST /v1/studies.", (j) => [td(j.request.kind), td(studyText(j.request))]);
}
async function loadStudies() {
  studies = await allPages(
    async (cursor) => ok(await api.GET("/v1/studies", { params: { query: { limit: 500, cursor } } }))
  );
  drawStudies();
  pollWhileActive();
}
function pollWhileActive() {
  const running = jobs.filter(active).length + studies.filter(active).length;
  $("polling").textContent = running > 0 ? `· ${running} active, updating every second` : "";
  if (running > 0) schedulePoll();
}
function schedulePoll() {
  if (pollTimer !== void 0) return;
  pollTimer = window.setTimeout(async () => {
    pollTimer = void 0;
    try {
      await loadCalibrations();
      await loadStudies();
      await loadHealth();
      if (selected?.kind === "calibration") await showCalibration(selected.id, false);
      if (selected?.kind === "study") await showStudy(selected.id, false);
    } catch (e) {
      report(e);
      schedulePoll();
    }
  }, POLL_MS);
}
function limitClass(status) {
  if (status === "over") return "overloaded";
  if (status === "possibly-over") return "possibly-overloaded";
  return "";
}
function vehicleStatus(t, v) {
  if (v.unweighed) return void 0;
  if (t.overloads) {
    if (t.overloads.over.some((p) => p.position === v.position)) return "over";
    if (t.overloads.possibly_over.some((p) => p.position === v.position)) return "possibly-over";
    return "within";
  }
  return v.limit?.status;
}
function imbalanceStatus(t, v) {
  if (!t.imbalances) return void 0;
  if (t.imbalances.over.some((p) => p.position === v.position)) return "over";
  if (t.imbalances.possibly_over.some((p) => p.position === v.position)) return "possibly-over";
  return v.side_to_side ? "within" : void 0;
}
function sidesUnchecked(t) {
  const site = sites.find((s) => s.id === t.site_id);
  return site?.layout?.rails === "both" ? "not checked (no two-rail calibration)" : "one reading per pair";
}
function imbalanceClass(status) {
  if (status === "over") return "imbalanced";
  if (status === "possibly-over") return "possibly-imbalanced";
  return "";
}
function sideText(d) {
  return `${kN(d.difference_n)} (${kN(d.min_n)}–${kN(d.max_n)}) kN, ${(100 * d.ratio).toFixed(1)} %`;
}
function vehicleChip(t, v) {
  const status = vehicleStatus(t, v);
  const side = imbalanceStatus(t, v);
  const cls = `vehicle-chip ${limitClass(status)} ${imbalanceClass(side)}`.replace(/\s+/g, " ").trim();
  const chip = el(
    "span",
    {
      class: cls,
      "data-position": String(v.position),
      "data-status": status ?? "unchecked",
      "data-imbalance": side ?? "unchecked"
    },
    `${v.position + 1} ${v.vehicle ?? "?"}`
  );
  if (status === "over") chip.append(el("span", { class: "badge" }, "over"));
  if (status === "possibly-over") chip.append(el("span", { class: "badge" }, "maybe"));
  if (side === "over") chip.append(el("span", { class: "badge side" }, "side"));
  if (side === "possibly-over") chip.append(el("span", { class: "badge side" }, "side?"));
  const flat = vehicleFlat(t, v.position);
  if (flat) {
    chip.classList.add(`flat-${flat}`);
    chip.setAttribute("data-flat", flat);
    chip.append(el("span", { class: `badge flat flat-${flat}` }, flat === "none" ? "flat" : `flat ${flat}`));
  }
  if (v.unweighed) {
    chip.classList.add("unweighed");
    chip.setAttribute("data-unweighed", v.unweighed.reason);
    chip.append(el("span", { class: "badge" }, "not weighed"));
    chip.title = unweighedText(v.unweighed);
    return chip;
  }
  chip.title = `${tonnes(v.estimate_n)} t, ${tonnes(v.min_n)}–${tonnes(v.max_n)} t` + (v.side_to_side ? `; ΔQ ${sideText(v.side_to_side)}` : "");
  return chip;
}
function unweighedText(u) {
  return `not weighed: ${u.reason.replace(/_/g, " ")}`;
}
function calibrationOffer(u) {
  if (!u.calibration_request) return el("span", { class: "muted" }, u.detail);
  return el(
    "details",
    { class: "calibration-request" },
    el("summary", {}, "calibration request (POST /v1/calibrations)"),
    el("pre", {}, JSON.stringify(u.calibration_request, null, 2))
  );
}
var ACTION_ORDER = ["over", "possibly", "unchecked", "ok"];
function flatAlarms(t) {
  return (t.flats ?? []).map((f) => f.alarm);
}
var ALARM_ORDER = ["stop", "plan", "none"];
function vehicleFlat(t, position) {
  const alarms = (t.flats ?? []).filter((f) => f.vehicle === position).map((f) => f.alarm);
  return ALARM_ORDER.find((a) => alarms.includes(a));
}
var ALARM_TEXT = {
  stop: "stop: over the stop limit",
  plan: "plan a repair: over the plan limit",
  none: "seen, below the plan limit"
};
function impactText(i) {
  const range = (lo, hi, f) => lo != null && hi != null ? ` (${f(lo)}–${f(hi)})` : "";
  const mm = (v) => (1e3 * v).toFixed(0);
  const peak = i.peak_n != null ? `${kN(i.peak_n)}${range(i.peak_min_n, i.peak_max_n, kN)} kN` : "—";
  const length = i.length_m != null ? `${mm(i.length_m)}${range(i.length_min_m, i.length_max_m, mm)} mm` : `beyond the table's flats${range(i.length_min_m, i.length_max_m, mm)}`;
  return `${i.alarm}: peak ${peak}, flat ${length}; tread covered ${(100 * i.tread_covered).toFixed(0)} %`;
}
function trainAction(t) {
  const over = t.overloads?.over.length ?? 0;
  const maybe = t.overloads?.possibly_over.length ?? 0;
  const badly = t.imbalances?.over.length ?? 0;
  const badlyMaybe = t.imbalances?.possibly_over.length ?? 0;
  const alarms = flatAlarms(t);
  const stop = alarms.filter((a) => a === "stop").length;
  const plan = alarms.filter((a) => a === "plan").length;
  const urgent = [
    over > 0 ? `${over} over` : "",
    badly > 0 ? `${badly} badly loaded` : "",
    stop > 0 ? `${stop} flat${stop > 1 ? "s" : ""} to stop for` : ""
  ].filter(Boolean);
  const check = [
    maybe > 0 ? `${maybe} possibly over` : "",
    badlyMaybe > 0 ? `${badlyMaybe} possibly badly loaded` : "",
    plan > 0 ? `${plan} flat${plan > 1 ? "s" : ""} to plan for` : "",
    // An incomplete train's verdicts are over its weighed vehicles only: never plainly "ok".
    t.train.complete === false ? `incomplete (${t.train.weighed_vehicle_count} of ${t.train.vehicle_count} weighed)` : ""
  ].filter(Boolean);
  if (urgent.length > 0) return { action: "over", text: `act: ${[...urgent, ...check].join(", ")}` };
  if (check.length > 0) return { action: "possibly", text: `check: ${check.join(", ")}` };
  if (!t.overloads) return { action: "unchecked", text: "not checked (no line category)" };
  return { action: "ok", text: "ok" };
}
var trains = [];
function idCell(kind, id) {
  return el("td", { class: "id" }, el("a", { href: `#${kind}-${id}`, title: id }, shortId(id)));
}
function clickable(tr, kind, id) {
  tr.classList.add("clickable");
  if (selected?.kind === kind && selected.id === id) tr.classList.add("selected");
  tr.addEventListener("click", (ev) => {
    if (ev.target?.closest("a")) ev.preventDefault();
    void choose(kind, id, true);
  });
  return tr;
}
function trainFilter() {
  const v = (id) => $(id).value;
  return { site: v("filter-site"), from: v("filter-from"), to: v("filter-to"), action: v("filter-action") };
}
function exportQuery() {
  const f = trainFilter();
  const q = new URLSearchParams();
  const name = ["trains"];
  if (f.site && f.site !== "-") {
    q.set("site_id", f.site);
    name.push(f.site);
  }
  if (f.from) {
    q.set("from", `${f.from}T00:00:00Z`);
    name.push(`from-${f.from}`);
  }
  if (f.to) {
    q.set("to", `${f.to}T23:59:59.999Z`);
    name.push(`to-${f.to}`);
  }
  if (f.action === "over") {
    q.set("status", "over,badly_loaded,flat");
    name.push("act");
  }
  if (f.action === "flat") {
    q.set("status", "flat");
    name.push("flat");
  }
  const text = q.toString();
  return { query: text ? `?${text}` : "", name: `${name.join("_")}.csv` };
}
async function exportTrains() {
  const err = $("trains-export-error");
  err.hidden = true;
  const { query, name } = exportQuery();
  const res = await fetch(`/v1/trains/export.csv${query}`, { headers: authHeaders() });
  if (!res.ok) {
    let detail = String(res.status);
    try {
      detail = problemText(await res.json(), res.status);
    } catch {
    }
    err.textContent = `Export failed: ${detail}`;
    err.hidden = false;
    return;
  }
  const more = res.headers.get("Link")?.includes('rel="next"') ?? false;
  const url = URL.createObjectURL(await res.blob());
  const a = el("a", { href: url, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  window.setTimeout(() => URL.revokeObjectURL(url), 1e4);
  if (more) {
    err.textContent = "The export holds the newest 5,000 trains only: narrow the dates for the rest.";
    err.hidden = false;
  }
}
function drawTrains() {
  const body = tbody("trains");
  const f = trainFilter();
  const shown = trains.map((t) => ({ t, a: trainAction(t) })).filter(({ t, a }) => {
    const day = t.created_at.slice(0, 10);
    if (f.site === "-" ? t.site_id : f.site && t.site_id !== f.site) return false;
    if (f.from && day < f.from) return false;
    if (f.to && day > f.to) return false;
    if (f.action === "flat") return (t.flats ?? []).length > 0;
    return !f.action || (f.action === "attention" ? a.action === "over" || a.action === "possibly" : a.action === f.action);
  }).sort((x, y) => ACTION_ORDER.indexOf(x.a.action) - ACTION_ORDER.indexOf(y.a.action));
  $("trains-count").textContent = trains.length === 0 ? "" : `${shown.length} of the ${trains.length} newest trains of this site and these days shown`;
  const filtered = f.site !== "" || f.from !== "" || f.to !== "" || f.action !== "";
  if (trains.length === 0 && !filtered) {
    emptyRow(body, "No trains weighed yet.");
    return;
  }
  if (shown.length === 0) {
    emptyRow(body, "No train matches the filters.");
    return;
  }
  body.replaceChildren(
    ...shown.map(({ t, a }) => {
      const over = t.overloads?.over.length ?? 0;
      const badly = t.imbalances?.over.length ?? 0;
      const badlyMaybe = t.imbalances?.possibly_over.length ?? 0;
      const status = td(a.text, `action action-${a.action}`);
      if (a.action === "possibly" && wideIntervals(t)) {
        status.append(el("span", { class: "hint-mark" }, "wide intervals: a site calibration would narrow them"));
      }
      const tr = el(
        "tr",
        { "data-id": t.id, "data-overloaded": String(over), "data-action": a.action },
        idCell("train", t.id),
        td(when(t.created_at)),
        td(t.site_id ? sites.find((s) => s.id === t.site_id)?.name ?? shortId(t.site_id) : "—"),
        td(t.line_category ?? "—"),
        status,
        el("td", { class: "chips" }, ...t.vehicles.map((v) => vehicleChip(t, v))),
        td(String(t.train.axle_count), "num"),
        td(tonnes(t.train.estimate_n), "num"),
        td(t.imbalances ? `${badly} badly loaded, ${badlyMaybe} possibly` : sidesUnchecked(t), badly > 0 ? "status-failed" : "")
      );
      tr.setAttribute("data-imbalanced", String(badly));
      if (over > 0) tr.classList.add("has-overload");
      return clickable(tr, "train", t.id);
    })
  );
}
async function loadTrains() {
  const f = trainFilter();
  const query = { limit: SHOWN };
  if (f.site && f.site !== "-") query.site_id = f.site;
  if (f.action === "flat") query.status = "flat";
  if (f.from) query.from = `${f.from}T00:00:00Z`;
  if (f.to) query.to = `${f.to}T23:59:59.999Z`;
  const page = ok(await api.GET("/v1/trains", { params: { query } }));
  trains = page.items;
  loadedAction = f.action;
  drawTrains();
}
var SERVER_FILTERS = /* @__PURE__ */ new Set(["filter-site", "filter-from", "filter-to"]);
var loadedAction = "";
async function loadEstimates() {
  const all = await allPages(
    async (cursor) => ok(await api.GET("/v1/estimates", { params: { query: { limit: 500, cursor } } }))
  );
  const body = tbody("estimates");
  const shown = all.slice(-SHOWN).reverse();
  if (shown.length === 0) {
    emptyRow(body, "No estimates yet.");
    return;
  }
  body.replaceChildren(
    ...shown.map((e) => {
      const tr = el(
        "tr",
        { "data-id": e.id },
        idCell("estimate", e.id),
        td(when(e.created_at)),
        td(shortId(e.calibration_id), "id"),
        td(e.speed_mps.toFixed(1), "num"),
        td(String(e.axles.length), "num"),
        td(kN(e.vehicle.estimate_n), "num"),
        td(`${kN(e.vehicle.min_n)}–${kN(e.vehicle.max_n)}`, "num")
      );
      return clickable(tr, "estimate", e.id);
    })
  );
}
function markSelected() {
  for (const tr of document.querySelectorAll("tbody tr.selected")) tr.classList.remove("selected");
  if (!selected) return;
  const table = { calibration: "calibrations", estimate: "estimates", train: "trains", study: "studies", site: "sites" }[selected.kind];
  tbody(table).querySelector(`tr[data-id="${selected.id}"]`)?.classList.add("selected");
}
var scrollPending = false;
var redrawChart = null;
function showDetails(title, ...parts) {
  redrawChart = null;
  $("details-title").textContent = title;
  $("details-empty").hidden = true;
  $("details").hidden = false;
  $("details-numbers").replaceChildren(...parts);
  if (scrollPending) {
    scrollPending = false;
    $("details-section").scrollIntoView({ block: "start" });
  }
}
function clearPlot() {
  const img = $("details-plot");
  img.removeAttribute("src");
  img.removeAttribute("data-loaded");
  $("details-figure").hidden = true;
  $("details-plot-error").hidden = true;
  if (plotUrl) URL.revokeObjectURL(plotUrl);
  plotUrl = null;
}
async function showPlot(path, caption) {
  clearPlot();
  const img = $("details-plot");
  const width = Math.min(900, Math.max(480, Math.floor($("details-section").clientWidth - 40)));
  const height = Math.round(width * 0.5);
  const url = `${path}?width=${width}&height=${height}`;
  const res = await fetch(url, { headers: authHeaders() });
  if (!res.ok) {
    let detail = "";
    try {
      detail = problemText(await res.json(), res.status);
    } catch {
      detail = String(res.status);
    }
    const err = $("details-plot-error");
    err.textContent = `Plot ${path} not available: ${detail}`;
    err.hidden = false;
    return;
  }
  const blob = await res.blob();
  plotUrl = URL.createObjectURL(blob.type ? blob : new Blob([blob], { type: "image/svg+xml" }));
  img.alt = caption;
  img.onload = () => img.setAttribute("data-loaded", "true");
  img.onerror = () => {
    const err = $("details-plot-error");
    err.textContent = `Plot ${path}: the image did not decode`;
    err.hidden = false;
  };
  img.src = plotUrl;
  $("details-caption").textContent = caption;
  $("details-figure").hidden = false;
}
function calibrationNumbers(c) {
  return gridTable(
    ["axle", "static kN", "mean kN", "std kN", "unsprung kg"],
    c.static_n.map((q, i) => [
      String(i + 1),
      kN(q),
      kN(c.mean_n[i] ?? NaN),
      kN(c.std_n[i] ?? NaN),
      (c.unsprung_mass_kg[i] ?? NaN).toFixed(0)
    ])
  );
}
async function showCalibration(id, fresh) {
  const j = ok(await api.GET("/v1/calibrations/{id}", { params: { path: { id } } }));
  if (selected?.kind !== "calibration" || selected.id !== id) return;
  const r = j.request;
  const { done, total } = j.progress;
  const parts = [
    kvTable([
      ["id", j.id],
      ["status", j.status],
      ["progress", `${done}/${total} profiles (${total > 0 ? Math.floor(100 * done / total) : 0} %)`],
      ["vehicle", r.vehicle],
      ["method", r.method],
      ["track class", String(r.track_class)],
      ["speed m/s", speedText(r)],
      ["profiles, seed", `${r.profiles}, ${r.seed}`],
      ["site", r.site_id ?? "default"],
      ["created", when(j.created_at)],
      ["finished", when(j.finished_at)]
    ])
  ];
  const res = j.result;
  if (res && "by_speed" in res) {
    parts.push(
      gridTable(
        ["speed m/s", "axle 1 mean kN", "axle 1 std kN", "largest std kN"],
        res.by_speed.map((c) => [
          c.speed_mps.toFixed(1),
          kN(c.mean_n[0] ?? NaN),
          kN(c.std_n[0] ?? NaN),
          kN(Math.max(...c.std_n))
        ])
      )
    );
  } else if (res) {
    parts.push(calibrationNumbers(res));
  }
  if (j.error) parts.push(el("p", { class: "error" }, `${j.error.field ?? ""} ${j.error.message}`));
  showDetails(`Calibration ${shortId(j.id)}`, ...parts);
  if (fresh || plottedStatus !== j.status) {
    if (j.status === "succeeded") {
      plottedStatus = j.status;
      await showPlot(`/v1/calibrations/${encodeURIComponent(id)}/histogram.svg`, "Calibration samples: histogram of the Monte Carlo readings");
    } else if (fresh) {
      plottedStatus = "";
      clearPlot();
    }
  }
}
var pct = (r) => `${(100 * r).toFixed(2)} %`;
function studyNumbers(j) {
  const r = j.request;
  const { done, total } = j.progress;
  const rows = [
    ["id", j.id],
    ["kind", r.kind],
    ["status", j.status],
    ["progress", `${done}/${total} steps (${total > 0 ? Math.floor(100 * done / total) : 0} %)`],
    ["asks", studyText(r)],
    ["created", when(j.created_at)],
    ["finished", when(j.finished_at)]
  ];
  const parts = [];
  const rep = j.result;
  if (rep?.kind === "layout") {
    rows.push(["target half-width", pct(rep.target_half_width_rel)]);
    const c = rep.cheapest;
    rows.push([
      "cheapest layout reaching it",
      c ? `${c.pairs} pairs (${c.family}), cribs ${c.cribs.join(", ")}: ${pct(c.half_width_rel)}, coverage ${c.coverage.toFixed(3)}` : `none: ${rep.limit ?? "—"}`
    ]);
    rows.push(["every crib", rep.dynamics.map((d) => `${d.speed_mps} m/s ${pct(d.every_crib_half_width_rel)}`).join("; ")]);
    parts.push(
      gridTable(
        ["pairs", "best family", "cribs", "half-width", "coverage"],
        bestByPairs(rep.layouts).map((l) => [String(l.pairs), l.family, l.cribs.join(", "), pct(l.half_width_rel), l.coverage.toFixed(3)])
      )
    );
  } else if (rep?.kind === "sensitivity") {
    rows.push(["cells, rows", `${rep.cells}, ${rep.rows.length}`]);
    rows.push(["dynamic load", rep.definition]);
    if (rep.warnings.length > 0) rows.push(["warnings", warningList(rep.warnings)]);
  }
  parts.unshift(kvTable(rows));
  if (j.error) parts.push(el("p", { class: "error" }, `${j.error.field ?? ""} ${j.error.message}`));
  return parts;
}
function bestByPairs(layouts) {
  const best = /* @__PURE__ */ new Map();
  for (const l of layouts) {
    const b = best.get(l.pairs);
    if (!b || l.half_width_rel < b.half_width_rel) best.set(l.pairs, l);
  }
  return [...best.values()].sort((a, b) => a.pairs - b.pairs);
}
async function showStudy(id, fresh) {
  const j = ok(await api.GET("/v1/studies/{id}", { params: { path: { id } } }));
  if (selected?.kind !== "study" || selected.id !== id) return;
  showDetails(`Study ${shortId(j.id)}`, ...studyNumbers(j));
  if (fresh || plottedStatus !== j.status) {
    if (j.status === "succeeded") {
      plottedStatus = j.status;
      const caption = j.request.kind === "layout" ? "Half-width against the number of gauge pairs, every layout studied" : "Dynamic load against speed per track class";
      await showPlot(`/v1/studies/${encodeURIComponent(id)}/plot.svg`, caption);
    } else if (fresh) {
      plottedStatus = "";
      clearPlot();
    }
  }
}
var wheelText = (w) => `${kN(w.estimate_n)} (${kN(w.min_n)}–${kN(w.max_n)})`;
function axleTable(axles) {
  const wheels = axles.some((a) => a.wheels && a.side_to_side);
  const flats = axles.some((a) => a.impact?.seen);
  const head = ["axle", "measured kN", "estimate kN", "interval kN", "limit"];
  if (wheels) head.push("left kN", "right kN", "ΔQ = L − R", "Q_max/Q_min", "side check");
  if (flats) head.push("wheel flat");
  const table = gridTable(
    head,
    axles.map((a, i) => {
      const row = [
        String(i + 1),
        kN(a.measured_n),
        kN(a.estimate_n),
        `${kN(a.min_n)}–${kN(a.max_n)}`,
        a.limit ? `${a.limit.category} ${a.limit.status}` : "—"
      ];
      if (wheels) {
        const d = a.side_to_side;
        row.push(
          a.wheels ? wheelText(a.wheels.left) : "—",
          a.wheels ? wheelText(a.wheels.right) : "—",
          d ? sideText(d) : "—",
          d ? `${d.wheel_load_ratio.toFixed(2)}:1 (limit ${d.wheel_load_ratio_limit})` : "—",
          d ? d.imbalance : "—"
        );
      }
      if (flats) row.push(a.impact?.seen ? impactText(a.impact) : "not seen");
      return row;
    }),
    (i) => {
      const a = axles[i];
      const flat = a?.impact?.seen ? `flat-${a.impact.alarm}` : "";
      return `${limitClass(a?.limit?.status)} ${imbalanceClass(a?.side_to_side?.imbalance)} ${flat}`.replace(/\s+/g, " ").trim();
    }
  );
  table.classList.add("axles");
  table.querySelectorAll("tbody tr").forEach((tr, i) => {
    tr.setAttribute("data-imbalance", axles[i]?.side_to_side?.imbalance ?? "unchecked");
    const impact = axles[i]?.impact;
    if (impact?.seen) tr.setAttribute("data-flat", impact.alarm);
  });
  return table;
}
function sideRows(e) {
  const rows = [];
  const d = e.vehicle.side_to_side;
  if (d) rows.push(["vehicle ΔQ = L − R", `${sideText(d)}: ${d.imbalance}`]);
  (e.running_gears ?? []).forEach((g, i) => {
    if (g.side_to_side) {
      const axles = g.axles.map((a) => a + 1).join(", ");
      rows.push([`running gear ${i + 1} (axles ${axles}) ΔQ`, `${sideText(g.side_to_side)}: ${g.side_to_side.imbalance}`]);
    }
  });
  return rows;
}
async function showEstimate(id) {
  const e = ok(await api.GET("/v1/estimates/{id}", { params: { path: { id } } }));
  showDetails(
    `Estimate ${shortId(e.id)}`,
    kvTable([
      ["id", e.id],
      ["calibration", e.calibration_id],
      ["estimator", e.estimator],
      ["confidence", String(e.confidence)],
      ["speed m/s", e.speed_mps.toFixed(2)],
      ["vehicle kN", `${kN(e.vehicle.estimate_n)} (${kN(e.vehicle.min_n)}–${kN(e.vehicle.max_n)})`],
      ...sideRows(e),
      ["warnings", warningList(e.warnings)]
    ]),
    axleTable(e.axles)
  );
  await showPlot(`/v1/estimates/${encodeURIComponent(id)}/intervals.svg`, "Axle and vehicle loads with their intervals");
}
function positionsText(ps) {
  const byName = /* @__PURE__ */ new Map();
  for (const p of ps) {
    const name = p.vehicle ?? "unidentified";
    byName.set(name, [...byName.get(name) ?? [], p.position]);
  }
  return [...byName.entries()].map(([name, pos]) => `${numbered(pos)} ${name}`).join("; ") || "none";
}
var halfWidthRel = (x) => x.estimate_n != null && x.min_n != null && x.max_n != null && x.estimate_n > 0 ? (x.max_n - x.min_n) / 2 / x.estimate_n : NaN;
var SITE_NARROWING = [7, 67];
function siteCalibrated(t, v) {
  if (v.calibration == null) return false;
  const id = t.calibration_ids[v.calibration];
  return jobs.find((j) => j.id === id)?.request.profile_source === "measured";
}
function wideIntervals(t) {
  const possibly = new Set((t.overloads?.possibly_over ?? []).map((p) => p.position));
  const vehicles = t.vehicles.filter((v) => possibly.has(v.position) && !siteCalibrated(t, v));
  if (vehicles.length === 0) return null;
  const axles = vehicles.flatMap(
    (v) => t.axles.slice(v.first_axle, v.first_axle + v.axle_count).filter((a) => a?.limit?.status === "possibly-over")
  );
  return { vehicles, axles };
}
var pctRange = (xs, digits = 1) => {
  const ok2 = xs.filter(Number.isFinite);
  if (ok2.length === 0) return "—";
  const lo = (100 * Math.min(...ok2)).toFixed(digits);
  const hi = (100 * Math.max(...ok2)).toFixed(digits);
  return lo === hi ? `${lo} %` : `${lo}–${hi} %`;
};
function intervalHint(t) {
  const wide = wideIntervals(t);
  if (!wide) return null;
  const axleRel = wide.axles.map(halfWidthRel);
  const vehicleRel = wide.vehicles.map(halfWidthRel);
  const [few, many] = SITE_NARROWING;
  const rel = (axleRel.length > 0 ? axleRel : vehicleRel).filter(Number.isFinite);
  const best = Math.min(...rel);
  const worst = Math.max(...rel);
  const settled = wide.axles.filter((a) => a.limit && Math.abs(a.estimate_n - a.limit.limit_n) > (a.max_n - a.min_n) / 2 / few).length;
  const widths = axleRel.length > 0 ? `an axle's interval is ± ${pctRange(axleRel)} of its load (a vehicle's ± ${pctRange(vehicleRel)})` : `a vehicle's interval is ± ${pctRange(vehicleRel)} of its load`;
  const decided = wide.axles.length > 0 ? `, which, if the estimates stayed where they are, would decide ${settled} of these ${wide.axles.length} straddling axles even at the smaller narrowing` : "";
  const site = sites.find((s) => s.id === t.site_id);
  const how = !site ? "It was weighed without a site: a site calibration needs a site with a measured profile (POST /v1/sites with measured_profile)." : site.measured_profile ? `${site.name} has a measured profile: a calibration there takes its profiles from it (profile source "measured", the default at such a site).` : `${site.name} has no measured profile yet: record one (the site's measured_profile), then calibrate there.`;
  return el(
    "p",
    { class: "hint", id: "train-hint", "data-half-width-min-pct": (100 * best).toFixed(2), "data-half-width-max-pct": (100 * worst).toFixed(2) },
    `${wide.vehicles.length} of ${t.vehicles.length} vehicles (${numbered(wide.vehicles.map((v) => v.position))}) are only possibly over: their intervals straddle the limit. With the class calibration they were weighed with, ${widths}. A site calibration, from a long enough record of the site's profile (±500 m there; ±40 m was too short), gave intervals ${few} to ${many} times narrower than a class calibration's at the same sites (docs/validation.md "Site calibration"): about ± ${pctRange([best / many, worst / few], 2)} here${decided}. ${how}`
  );
}
var SVG_NS = "http://www.w3.org/2000/svg";
function svg(tag, attrs, text) {
  const e = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (text !== void 0) e.textContent = text;
  return e;
}
function niceTicks(lo, hi, count) {
  const raw = (hi - lo) / Math.max(count, 1);
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = ([1, 2, 2.5, 5, 10].find((m) => m * mag >= raw) ?? 10) * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push(Number(v.toPrecision(12)));
  return out;
}
var STATUS_FILL = { over: "#c2281d", "possibly-over": "#e08a00", within: "#2c7bb6" };
var FLAT_STROKE = { stop: "#8e0152", plan: "#9a7300", none: "#666666" };
var ROW_PX = 22;
var LINE_PX = 16;
function drawChart(host, names, columns, flats = []) {
  const width = Math.max(320, Math.floor(host.parentElement?.clientWidth ?? 800));
  host.replaceChildren();
  host.setAttribute("width", String(width));
  const texts = svg("g", { class: "names" });
  host.append(texts);
  let nameW = 0;
  for (const n of names) {
    const t = svg("text", { x: 0, y: 0, class: "label name" }, n);
    texts.append(t);
    nameW = Math.max(nameW, t.getComputedTextLength());
  }
  texts.replaceChildren();
  const gap = 16;
  const left = Math.ceil(nameW) + gap;
  const colW = (width - left - gap * (columns.length - 1) - 8) / Math.max(columns.length, 1);
  const headLines = 1 + Math.max(0, ...columns.map((c) => c.limits.length));
  const top = headLines * LINE_PX + 6;
  const plotH = names.length * ROW_PX;
  const height = top + plotH + LINE_PX + 8;
  host.setAttribute("height", String(height));
  host.setAttribute("viewBox", `0 0 ${width} ${height}`);
  names.forEach((n, i) => {
    const y = top + i * ROW_PX + ROW_PX / 2 + 4;
    host.append(svg("text", { x: 0, y, class: "label name", "data-row": i }, n));
  });
  flats.forEach((a, i) => {
    if (!a) return;
    const [cx, cy, s] = [left - gap / 2, top + i * ROW_PX + ROW_PX / 2, 5];
    const mark = svg("polygon", {
      points: `${cx - s},${cy - s} ${cx + s},${cy - s} ${cx},${cy + s}`,
      class: "flat",
      "data-row": i,
      "data-alarm": a,
      fill: a === "none" ? "white" : FLAT_STROKE[a],
      stroke: FLAT_STROKE[a],
      "stroke-width": 1.5
    });
    mark.append(svg("title", {}, `wheel flat: ${ALARM_TEXT[a]}`));
    host.append(mark);
  });
  columns.forEach((c, k) => {
    const x0 = left + k * (colW + gap);
    const values = c.bars.flatMap((b) => b ? [b[0], b[2]] : []).concat(c.limits.map((l) => l.value));
    let lo = Math.min(...values);
    let hi = Math.max(...values);
    if (!Number.isFinite(lo)) [lo, hi] = [0, 1];
    const pad = 0.05 * Math.max(hi - lo, Math.abs(hi) * 1e-3, 1e-9);
    lo -= pad;
    hi += pad;
    const x = (v) => x0 + (v - lo) / (hi - lo) * colW;
    const title = svg("text", { x: x0, y: LINE_PX - 3, class: "label title" }, c.title);
    host.append(title);
    for (let n = c.title.length; n > 4 && title.getComputedTextLength() > colW; n--) title.textContent = `${c.title.slice(0, n - 1)}…`;
    if (title.textContent !== c.title) title.append(svg("title", {}, c.title));
    host.append(svg("rect", { x: x0, y: top, width: colW, height: plotH, fill: "#f7f9fa", stroke: "#d5dbe1" }));
    c.limits.forEach((l, j) => {
      const xl = x(l.value);
      host.append(svg("line", { x1: xl, x2: xl, y1: top - 4, y2: top + plotH, stroke: "#c2281d", "stroke-dasharray": "6 3", class: "limit" }));
      const label = svg("text", { x: xl + 3, y: (j + 2) * LINE_PX - 3, class: "label limit-label", fill: "#c2281d" }, l.label);
      host.append(label);
      const w = label.getComputedTextLength();
      if (xl + 3 + w > x0 + colW) label.setAttribute("x", String(Math.max(x0, xl - 3 - w)));
    });
    c.bars.forEach((b, i) => {
      if (!b) return;
      const y = top + i * ROW_PX;
      const fill = STATUS_FILL[c.status[i] ?? "within"] ?? "#2c7bb6";
      host.append(
        svg("rect", {
          x: x(b[0]),
          y: y + 5,
          width: Math.max(1, x(b[2]) - x(b[0])),
          height: ROW_PX - 10,
          fill,
          "fill-opacity": 0.45,
          stroke: fill,
          class: "bar",
          "data-row": i,
          "data-status": c.status[i] ?? "unchecked"
        })
      );
      host.append(svg("line", { x1: x(b[1]), x2: x(b[1]), y1: y + 3, y2: y + ROW_PX - 3, stroke: "#111", "stroke-width": 2, class: "estimate" }));
    });
    const ticks = niceTicks(lo, hi, Math.max(2, Math.floor(colW / 70)));
    let lastRight = -Infinity;
    for (const v of ticks) {
      const xv = x(v);
      host.append(svg("line", { x1: xv, x2: xv, y1: top + plotH, y2: top + plotH + 4, stroke: "#5f6b76" }));
      const t = svg("text", { x: xv, y: top + plotH + LINE_PX, "text-anchor": "middle", class: "label tick" }, c.tick(v));
      host.append(t);
      const w = t.getComputedTextLength();
      if (xv - w / 2 < lastRight + 6 || xv + w / 2 > x0 + colW + gap / 2) t.remove();
      else lastRight = xv + w / 2;
    }
  });
}
function trainChart(t) {
  const host = svg("svg", { id: "train-chart", role: "img", "aria-label": "each vehicle's heaviest axle and side-to-side ratio with their intervals" });
  const heaviest = t.vehicles.map((v) => {
    const axles = t.axles.slice(v.first_axle, v.first_axle + v.axle_count);
    return axles.reduce((m, a) => a && (!m || a.max_n > m.max_n) ? a : m, null);
  });
  const limit = t.axles.find((a) => a?.limit)?.limit;
  const t_ = (n) => n / 9806.65;
  const columns = [
    {
      title: "heaviest axle (t): interval and estimate",
      bars: heaviest.map((a) => a ? [t_(a.min_n), t_(a.estimate_n), t_(a.max_n)] : null),
      status: heaviest.map((a) => a?.limit?.status),
      limits: limit ? [{ value: t_(limit.limit_n), label: `EN 15528 ${limit.category}: ${t_(limit.limit_n).toFixed(1)} t per axle` }] : [],
      tick: (v) => v.toFixed(1)
    }
  ];
  const ratios = t.vehicles.map((v) => v.side_to_side ?? null);
  const first = ratios.find((d) => d);
  if (t.imbalances && first) {
    const l = first.wheel_load_ratio_limit;
    const r = (l - 1) / (l + 1);
    columns.push({
      title: "side to side ΔQ/(Q_L + Q_R) (%)",
      bars: ratios.map((d) => d ? [100 * d.ratio_min, 100 * d.ratio, 100 * d.ratio_max] : null),
      status: t.vehicles.map((v) => imbalanceStatus(t, v)),
      limits: [
        { value: -100 * r, label: `${l}:1 heavier right: −${(100 * r).toFixed(1)} %` },
        { value: 100 * r, label: `${l}:1 heavier left: +${(100 * r).toFixed(1)} %` }
      ],
      tick: (v) => v.toFixed(0)
    });
  }
  const names = t.vehicles.map((v) => `${v.position + 1} ${v.vehicle ?? "unidentified"}`);
  const figure = el(
    "figure",
    { class: "chart" },
    host,
    el(
      "figcaption",
      { class: "muted" },
      "bar: interval min–max; tick: estimate; red over the limit, orange straddling it (possibly over), blue within; triangle: a wheel flat seen (filled: stop or plan)"
    )
  );
  const flats = t.vehicles.map((v) => vehicleFlat(t, v.position));
  return { figure, draw: () => drawChart(host, names, columns, flats) };
}
async function showTrain(id) {
  const t = ok(await api.GET("/v1/trains/{id}", { params: { path: { id } } }));
  const sides = t.imbalances != null;
  const head = ["#", "vehicle", "identified", "axles", "estimate t", "interval t", "mean axle t", "line check", "not weighed"];
  if (sides) head.push("vehicle ΔQ = L − R", "side check (worst wheelset, bogie or vehicle)");
  const vehicles = gridTable(
    head,
    t.vehicles.map((v) => {
      const row = [
        String(v.position + 1),
        v.vehicle ?? "?",
        v.identification,
        String(v.axle_count),
        v.unweighed ? unweighedText(v.unweighed) : tonnes(v.estimate_n),
        v.unweighed ? "—" : `${tonnes(v.min_n)}–${tonnes(v.max_n)}`,
        tonnes(v.mean_axle_load_n),
        v.unweighed ? "not weighed" : vehicleStatus(t, v) ?? "not checked",
        v.unweighed ? calibrationOffer(v.unweighed) : "—"
      ];
      if (sides) row.push(v.side_to_side ? sideText(v.side_to_side) : "—", imbalanceStatus(t, v) ?? "not checked");
      return row;
    }),
    (i) => {
      const v = t.vehicles[i];
      return v ? `${limitClass(vehicleStatus(t, v))} ${imbalanceClass(imbalanceStatus(t, v))}`.trim() : "";
    }
  );
  vehicles.id = "train-vehicles";
  vehicles.querySelectorAll("tbody tr").forEach((tr, i) => {
    const v = t.vehicles[i];
    if (v) {
      tr.setAttribute("data-position", String(v.position));
      tr.setAttribute("data-status", vehicleStatus(t, v) ?? "unchecked");
      tr.setAttribute("data-imbalance", imbalanceStatus(t, v) ?? "unchecked");
    }
  });
  const action = trainAction(t);
  const chart = trainChart(t);
  const apiPicture = el("button", { type: "button", id: "train-api-plot" }, "Show the API's picture (GET /v1/trains/{id}/intervals.svg)");
  apiPicture.addEventListener("click", () => {
    void showPlot(`/v1/trains/${encodeURIComponent(id)}/intervals.svg`, "The API's picture: axle and vehicle loads with their intervals").catch(report);
  });
  const parts = [
    kvTable([
      ["id", t.id],
      ["status", action.text],
      ["created", when(t.created_at)],
      ["site", t.site_id ? sites.find((s) => s.id === t.site_id)?.name ?? t.site_id : "none (default site)"],
      ["direction", t.direction],
      ["line category", t.line_category ?? "not checked"],
      ["train t", `${tonnes(t.train.estimate_n)} (${tonnes(t.train.min_n)}–${tonnes(t.train.max_n)})`],
      ["axles, vehicles", `${t.train.axle_count}, ${t.train.vehicle_count}`],
      [
        "weighed",
        t.train.complete ? "the whole train" : `incomplete: ${t.train.weighed_vehicle_count} of ${t.train.vehicle_count} vehicles (${t.train.weighed_axle_count} axles); the totals and verdicts are over those only`
      ],
      ["over", t.overloads ? positionsText(t.overloads.over) : "—"],
      ["possibly over", t.overloads ? positionsText(t.overloads.possibly_over) : "—"],
      ["badly loaded side to side", t.imbalances ? positionsText(t.imbalances.over) : `— (${sidesUnchecked(t)})`],
      ["possibly badly loaded", t.imbalances ? positionsText(t.imbalances.possibly_over) : "—"],
      ["train ΔQ = L − R", t.train.side_to_side ? sideText(t.train.side_to_side) : "—"],
      ["wheel flats", flatsText(t)],
      ["warnings", warningList(t.warnings)]
    ])
  ];
  const hint = intervalHint(t);
  if (hint) parts.push(hint);
  const flats = flatsTable(t);
  if (flats) parts.push(flats);
  parts.push(chart.figure, vehicles, apiPicture);
  clearPlot();
  showDetails(`Train ${shortId(t.id)}`, ...parts);
  chart.draw();
  redrawChart = chart.draw;
}
function flatsTable(t) {
  if (!t.flats || t.flats.length === 0) return null;
  const flats = [...t.flats].sort(
    (a, b) => ALARM_ORDER.indexOf(a.alarm) - ALARM_ORDER.indexOf(b.alarm) || a.vehicle - b.vehicle || a.axle - b.axle
  );
  const wheels = flats.some((f) => f.wheel);
  const head = ["alarm", "vehicle", "axle"];
  if (wheels) head.push("wheel");
  head.push("peak kN (interval)", "flat length mm (interval)", "tread covered");
  const impactOf = (f) => {
    const v = t.vehicles.find((x) => x.position === f.vehicle);
    return v ? t.axles[v.first_axle + f.axle]?.impact : void 0;
  };
  const mm = (v) => (1e3 * v).toFixed(0);
  const table = gridTable(
    head,
    flats.map((f) => {
      const v = t.vehicles.find((x) => x.position === f.vehicle);
      const i = impactOf(f);
      const range = (lo, hi, fmt) => lo != null && hi != null ? ` (${fmt(lo)}–${fmt(hi)})` : "";
      const row = [ALARM_TEXT[f.alarm], `${f.vehicle + 1} ${v?.vehicle ?? "?"}`, String(f.axle + 1)];
      if (wheels) row.push(f.wheel ?? "—");
      row.push(
        `${kN(f.peak_n)}${range(i?.peak_min_n, i?.peak_max_n, kN)}`,
        f.length_m != null ? `${mm(f.length_m)}${range(i?.length_min_m, i?.length_max_m, mm)}` : "beyond the table's flats",
        i ? `${(100 * i.tread_covered).toFixed(0)} %` : "—"
      );
      return row;
    }),
    (k) => `flat-${flats[k]?.alarm ?? "none"}`
  );
  table.id = "train-flats";
  table.querySelectorAll("tbody tr").forEach((tr, k) => {
    const f = flats[k];
    if (!f) return;
    tr.setAttribute("data-alarm", f.alarm);
    tr.setAttribute("data-position", String(f.vehicle));
    tr.setAttribute("data-axle", String(f.axle));
  });
  return table;
}
function flatsText(t) {
  if (!t.flats) return "not looked at (a train given by its readings, or a two-rail record)";
  if (t.flats.length === 0) return "none seen on the tread covered";
  const count = (a) => t.flats?.filter((f) => f.alarm === a).length ?? 0;
  return ALARM_ORDER.filter((a) => count(a) > 0).map((a) => `${count(a)} ${a === "none" ? "below the plan limit" : `to ${a === "stop" ? "stop for" : "plan for"}`}`).join(", ");
}
var pctOf = (r, digits = 2) => r == null ? "—" : `${(100 * r).toFixed(digits)} %`;
function driftText(d) {
  if (d.status === "drifting") return `drifting since ${when(d.since)}: the site has changed since its baseline; recalibrate`;
  if (d.status === "ok") return "ok: no change since the baseline";
  return `insufficient: ${d.baseline_passages} of the 20 reference passages a baseline needs`;
}
function driftChart(d) {
  const host = svg("svg", { id: "drift-chart", role: "img", "aria-label": "the reference passages' residuals and the drift monitor's CUSUMs" });
  const draw = () => {
    const width = Math.max(320, Math.floor(host.parentElement?.clientWidth ?? 800));
    const left = 56;
    const right = 8;
    const panelH = 150;
    const gap = 36;
    const top = LINE_PX + 4;
    const height = top + 2 * panelH + gap + LINE_PX + 8;
    host.replaceChildren();
    host.setAttribute("width", String(width));
    host.setAttribute("height", String(height));
    host.setAttribute("viewBox", `0 0 ${width} ${height}`);
    const n = d.series.length;
    const x = (i) => left + (i + 0.5) / Math.max(n, 1) * (width - left - right);
    const panel = (y0, title, values, lines, tick) => {
      let lo2 = Math.min(0, ...values, ...lines.map((l) => l.value));
      let hi2 = Math.max(0, ...values, ...lines.map((l) => l.value));
      const pad = 0.08 * Math.max(hi2 - lo2, 1e-9);
      lo2 -= pad;
      hi2 += pad;
      const y = (v) => y0 + panelH - (v - lo2) / (hi2 - lo2) * panelH;
      host.append(svg("text", { x: left, y: y0 - 5, class: "label title" }, title));
      host.append(svg("rect", { x: left, y: y0, width: width - left - right, height: panelH, fill: "#f7f9fa", stroke: "#d5dbe1" }));
      for (const v of niceTicks(lo2, hi2, 4)) {
        host.append(svg("line", { x1: left - 4, x2: left, y1: y(v), y2: y(v), stroke: "#5f6b76" }));
        host.append(svg("text", { x: left - 6, y: y(v) + 4, "text-anchor": "end", class: "label tick" }, tick(v)));
      }
      for (const l of lines) {
        host.append(svg("line", { x1: left, x2: width - right, y1: y(l.value), y2: y(l.value), stroke: "#c2281d", "stroke-dasharray": l.dash, class: "limit" }));
        host.append(svg("text", { x: width - right - 4, y: y(l.value) - 3, "text-anchor": "end", class: "label limit-label", fill: "#c2281d" }, l.label));
      }
      return y;
    };
    const residuals = d.series.map((p) => 100 * p.residual_rel);
    const yr = panel(top, "residual (estimate − known) / known, %", residuals, [{ value: 0, label: "0", dash: "2 3" }], (v) => v.toFixed(2));
    d.series.forEach((p, i) => {
      const base = p.cusum_high == null;
      host.append(
        svg("circle", { cx: x(i), cy: yr(100 * p.residual_rel), r: 3, fill: base ? "#9aa5b1" : "#2c7bb6", class: base ? "point baseline" : "point" }, void 0)
      );
    });
    const y1 = top + panelH + gap;
    const hi = d.series.map((p) => p.cusum_high ?? 0);
    const lo = d.series.map((p) => -(p.cusum_low ?? 0));
    const yc = panel(y1, "CUSUM: S⁺ up, −S⁻ down (baseline standard deviations)", [...hi, ...lo], [
      { value: d.cusum_h, label: `h = ${d.cusum_h}`, dash: "6 3" },
      { value: -d.cusum_h, label: `−h`, dash: "6 3" }
    ], (v) => v.toFixed(0));
    const line = (vals, colour, cls) => {
      const pts = d.series.flatMap((p, i) => p.cusum_high == null ? [] : [`${x(i).toFixed(1)},${yc(vals[i] ?? 0).toFixed(1)}`]);
      if (pts.length > 0) host.append(svg("polyline", { points: pts.join(" "), fill: "none", stroke: colour, "stroke-width": 2, class: cls }));
    };
    line(hi, "#2c7bb6", "cusum-high");
    line(lo, "#7b3294", "cusum-low");
    const tripped = d.series.findIndex((p) => (p.cusum_high ?? 0) > d.cusum_h || (p.cusum_low ?? 0) > d.cusum_h);
    if (d.status === "drifting" && tripped >= 0) {
      host.append(svg("line", { x1: x(tripped), x2: x(tripped), y1: top, y2: y1 + panelH, stroke: "#c2281d", class: "tripped" }));
    }
    host.append(svg("text", { x: left, y: height - 4, class: "label tick" }, `${n} reference passage${n === 1 ? "" : "s"}, in recorded order`));
  };
  const figure = el(
    "figure",
    { class: "chart" },
    host,
    el("figcaption", { class: "muted" }, "grey: a reference's baseline (its first 20 passages since its calibration); blue: monitored; red line: the passage that tripped the monitor")
  );
  return { figure, draw };
}
async function showSite(id) {
  const site = ok(await api.GET("/v1/sites/{id}", { params: { path: { id } } }));
  const d = ok(await api.GET("/v1/sites/{id}/drift", { params: { path: { id } } }));
  const refs = ok(await api.GET("/v1/sites/{id}/references", { params: { path: { id } } }));
  const parts = [
    kvTable([
      ["id", site.id],
      ["name", site.name],
      ["drift", el("span", { id: "drift-status", "data-status": d.status, class: d.status === "drifting" ? "over" : "" }, driftText(d))],
      ["reference passages", `${d.passages} (${d.baseline_passages} in baselines)`],
      ["bias against the known masses", d.bias_rel == null ? "— (fewer than two passages)" : `${pctOf(d.bias_rel)} (95 %: ${pctOf(d.bias_min_rel)} to ${pctOf(d.bias_max_rel)})`],
      ["CUSUM", `k = ${d.cusum_k}, h = ${d.cusum_h}`],
      [
        "references",
        refs.items.length === 0 ? "none: POST /v1/sites/{id}/references" : refs.items.map((r) => `${r.name} (${r.vehicle}${r.tag ? `, tag ${r.tag}` : ""}, ${tonnes(r.known_n)} t ± ${pctOf(r.uncertainty_rel, 1)})`).join("; ")
      ]
    ])
  ];
  const chart = driftChart(d);
  parts.push(chart.figure);
  clearPlot();
  showDetails(`Site ${site.name}`, ...parts);
  chart.draw();
  redrawChart = chart.draw;
}
async function choose(kind, id, scroll = true) {
  selected = { kind, id };
  scrollPending = scroll;
  markSelected();
  if (window.location.hash !== `#${kind}-${id}`) history.replaceState(null, "", `#${kind}-${id}`);
  try {
    if (kind === "calibration") await showCalibration(id, true);
    else if (kind === "study") await showStudy(id, true);
    else if (kind === "estimate") await showEstimate(id);
    else if (kind === "site") await showSite(id);
    else await showTrain(id);
  } catch (e) {
    selected = null;
    markSelected();
    report(e);
  }
}
var KINDS = ["calibration", "estimate", "train", "study", "site"];
function openFromHash() {
  const m = /^#(calibration|estimate|train|study|site)-(.+)$/.exec(window.location.hash);
  const kind = KINDS.find((k) => k === m?.[1]);
  const id = m?.[2] ? decodeURIComponent(m[2]) : "";
  if (kind && id && !(selected?.kind === kind && selected.id === id)) void choose(kind, id, true);
}
function fields(form) {
  const out = {};
  new FormData(form).forEach((v, k) => {
    out[k] = String(v).trim();
  });
  return out;
}
function num(f, name) {
  const v = Number(f[name]);
  if (f[name] === "" || !Number.isFinite(v)) throw new ApiFailure(`${name}: must be a number`, 0);
  return v;
}
async function submitCalibration(form) {
  const f = fields(form);
  const site = sites.find((s) => s.id === f.site_id);
  const body = {
    vehicle: f.vehicle ?? "",
    speed_mps: num(f, "speed_mps"),
    profiles: num(f, "profiles"),
    seed: num(f, "seed")
  };
  if (site) body.site_id = site.id;
  if (!(site && site.track_class != null)) body.track_class = num(f, "track_class");
  const acc = ok(await api.POST("/v1/calibrations", { body }));
  say(`Calibration ${acc.id} ${acc.status}.`);
  await loadCalibrations();
  await choose("calibration", acc.id);
}
async function submitStudy(form) {
  const f = fields(form);
  const text = f.speeds_mps ?? "";
  if (text.includes(",")) {
    throw new ApiFailure("speeds_mps: separate speeds with spaces and write decimals with a point (15.5 20 25)", 0);
  }
  const speeds = text.split(/\s+/).filter((v) => v !== "");
  const speeds_mps = speeds.map(Number);
  if (speeds.length === 0 || speeds_mps.some((v) => !Number.isFinite(v))) {
    throw new ApiFailure("speeds_mps: give one speed or a band of speeds in m/s, separated by spaces", 0);
  }
  const body = {
    kind: "layout",
    vehicle: f.vehicle ?? "",
    track_class: num(f, "track_class"),
    speeds_mps,
    // 12 significant digits: 1.1 % is 0.011, as an identical request typed as JSON would say.
    target_half_width_rel: Number((num(f, "target_pct") / 100).toPrecision(12)),
    max_pairs: num(f, "max_pairs"),
    max_cribs: num(f, "max_cribs"),
    profiles: num(f, "profiles"),
    trials: num(f, "trials"),
    seed: num(f, "seed")
  };
  const acc = ok(await api.POST("/v1/studies", { body }));
  say(`Layout study ${acc.id} ${acc.status}.`);
  await loadStudies();
  await choose("study", acc.id);
}
function parseVehicles(text) {
  const out = [];
  text.split("\n").forEach((line, i) => {
    const [name, loads] = line.trim().split(/\s+/, 2);
    if (!name) return;
    const v = { vehicle: name };
    if (loads) {
      const axles = loads.split(",");
      if (axles.some((a) => a.split("/").some((p) => p.trim() === ""))) {
        throw new ApiFailure(`vehicles line ${i + 1}: a load is missing (give every load in N, separated by commas)`, 0);
      }
      const wheels = axles.some((a) => a.includes("/"));
      const n = wheels ? axles.flatMap((a) => a.split("/")).map(Number) : axles.map(Number);
      if (wheels && axles.some((a) => a.split("/").length !== 2)) {
        throw new ApiFailure(`vehicles line ${i + 1}: wheel loads go left/right for every axle (N), as 120000/100000,…`, 0);
      }
      if (n.some((x) => !Number.isFinite(x))) {
        throw new ApiFailure(`vehicles line ${i + 1}: loads must be numbers (N) separated by commas`, 0);
      }
      if (wheels) v.wheel_loads_n = n;
      else v.axle_loads_n = n;
    }
    out.push(v);
  });
  if (out.length === 0) throw new ApiFailure("vehicles: give at least one vehicle", 0);
  return out;
}
async function submitTrain(form) {
  const f = fields(form);
  const site = sites.find((s) => s.id === f.site_id);
  const sim = {
    train: { vehicles: parseVehicles(f.vehicles ?? "") },
    speed_mps: num(f, "speed_mps"),
    profile: { track_class: num(f, "track_class"), seed: num(f, "seed") }
  };
  if (site) sim.site_id = site.id;
  const stored = ok(await api.POST("/v1/simulations", { body: sim }));
  const weigh = { simulation_id: stored.id };
  if (f.line_category) weigh.line_category = f.line_category;
  if (site) weigh.site_id = site.id;
  else {
    const ids = jobs.filter((j) => j.status === "succeeded" && !j.request.site_id).map((j) => j.id).reverse().slice(0, 256);
    if (ids.length === 0) throw new ApiFailure("no succeeded calibration without a site: submit one first", 0);
    weigh.calibration_ids = ids;
  }
  const train = ok(await api.POST("/v1/trains", { body: weigh }));
  const over = train.overloads?.over.length ?? 0;
  const badly = train.imbalances ? `, ${train.imbalances.over.length} badly loaded side to side` : "";
  say(`Train ${train.id} weighed: ${train.train.vehicle_count} vehicles, ${over} over the line's limit${badly}.`);
  await loadTrains();
  await choose("train", train.id);
}
function report(e) {
  if (e instanceof ApiFailure && (e.status === 401 || e.status === 403)) {
    say(`${e.message}. Enter an API key above.`, true);
    $("key-state").textContent = e.status === 401 ? "key needed" : "key lacks the write scope";
  } else {
    say(e instanceof Error ? e.message : String(e), true);
  }
}
async function refreshAll() {
  try {
    await loadHealth();
    await loadSites();
    await loadVehicles();
    await loadCalibrations();
    await loadStudies();
    await loadTrains();
    await loadEstimates();
    say("");
  } catch (e) {
    report(e);
  }
}
function showKeyState() {
  $("key-state").textContent = apiKey() ? "key set for this tab" : "no key";
}
function onSubmit(id, button, action) {
  const form = $(id);
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    const b = $(button);
    b.disabled = true;
    action(form).catch(report).finally(() => {
      b.disabled = false;
    });
  });
}
function start() {
  const keyForm = $("key-form");
  const keyInput = $("key-input");
  keyForm.addEventListener("submit", (ev) => {
    ev.preventDefault();
    const k = keyInput.value.trim();
    if (k) sessionStorage.setItem(KEY_STORAGE, k);
    else sessionStorage.removeItem(KEY_STORAGE);
    keyInput.value = "";
    showKeyState();
    void refreshAll().then(openFromHash);
  });
  $("key-forget").addEventListener("click", () => {
    sessionStorage.removeItem(KEY_STORAGE);
    showKeyState();
    void refreshAll();
  });
  onSubmit("calibration-form", "cal-submit", submitCalibration);
  onSubmit("train-form", "train-submit", submitTrain);
  onSubmit("study-form", "study-submit", submitStudy);
  const filter = $("train-filter");
  const refilter = (ev) => {
    const id = ev.target?.id ?? "";
    const action = trainFilter().action;
    if (SERVER_FILTERS.has(id) || id === "filter-action" && action === "flat" !== (loadedAction === "flat")) void loadTrains().catch(report);
    else drawTrains();
  };
  filter.addEventListener("change", refilter);
  filter.addEventListener("submit", (ev) => ev.preventDefault());
  $("trains-export").addEventListener("click", () => void exportTrains());
  filter.addEventListener("reset", () => window.setTimeout(() => void loadTrains().catch(report), 0));
  window.addEventListener("hashchange", openFromHash);
  let resizing = 0;
  window.addEventListener("resize", () => {
    window.cancelAnimationFrame(resizing);
    resizing = window.requestAnimationFrame(() => redrawChart?.());
  });
  showKeyState();
  void refreshAll().then(openFromHash);
}
start();
