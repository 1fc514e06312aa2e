// The operator's dashboard: bridges in service with the advice in force, the latest
// events, one event's risk along a bridge's deck and its vehicles at risk, kept up to
// date by the tenant's event stream. Only the public API is used (the same contract as
// any client); nothing is loaded from elsewhere.

const KEY_STORAGE = "quakedrive.api_key";
const SVG = "http://www.w3.org/2000/svg";
const VEHICLES_SHOWN = 20;

const state = {
  key: sessionStorage.getItem(KEY_STORAGE) || "",
  event: null,
  bridge: null,
  lastFeedId: null,
  stream: null,
  allVehicles: false,
};

class ApiError extends Error {
  constructor(status, detail) {
    super(detail);
    this.status = status;
  }
}

async function api(path, init = {}) {
  const headers = new Headers(init.headers || {});
  if (state.key) headers.set("Authorization", `Bearer ${state.key}`);
  if (init.body) headers.set("Content-Type", "application/json");
  const response = await fetch(path, { ...init, headers });
  if (!response.ok) {
    let detail = response.statusText;
    try {
      detail = (await response.json()).detail || detail;
    } catch (_) {
      // Not a problem document: the status line says it.
    }
    if (response.status === 401) askForKey(detail);
    throw new ApiError(response.status, detail);
  }
  return response.json();
}

/** An element with attributes and children (text children are text nodes, never HTML). */
function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attrs)) {
    if (value === undefined || value === null || value === false) continue;
    if (name === "onclick") node.addEventListener("click", value);
    else node.setAttribute(name, value === true ? "" : String(value));
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

function svg(tag, attrs = {}, text) {
  const node = document.createElementNS(SVG, tag);
  for (const [name, value] of Object.entries(attrs)) node.setAttribute(name, String(value));
  if (text !== undefined) node.textContent = text;
  return node;
}

function level(name) {
  return el("span", { class: `level ${name || "none"}`, "data-level": name || "" }, name || "no advice");
}

function time(iso) {
  if (!iso) return "";
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toISOString().replace("T", " ").replace(/\.\d+Z$/, " UTC");
}

function fixed(x, digits = 2) {
  return typeof x === "number" && Number.isFinite(x) ? x.toFixed(digits) : "";
}

function reasonText(r) {
  const where = r.section ? ` in ${r.section}` : "";
  return `${r.measure} ${r.value} ≥ ${r.threshold}${where} → ${r.level}`;
}

function askForKey(detail) {
  const form = document.getElementById("key-form");
  form.hidden = false;
  document.getElementById("key-error").textContent = detail || "";
}

// --- bridges in service ---------------------------------------------------------------

async function loadBridges() {
  const list = await api("/v1/bridges/in-service");
  const body = document.querySelector("#bridges tbody");
  const statuses = await Promise.all(
    list.items.map((b) =>
      api(`/v1/bridges/${encodeURIComponent(b.bridge)}/status`).catch(() => null),
    ),
  );
  body.replaceChildren(
    ...list.items.map((b, i) => {
      const s = statuses[i] || {};
      const advice = s.advice || {};
      const reasons = (advice.reasons || []).filter((r) => r.level === s.level);
      return el(
        "tr",
        { "data-bridge": b.bridge },
        el("td", {}, el("strong", {}, advice.name || b.bridge), el("div", { class: "sub" }, b.bridge)),
        el("td", {}, level(s.level)),
        el("td", {}, advice.action || ""),
        el(
          "td",
          {},
          s.event
            ? el("a", { href: "#", onclick: (e) => (e.preventDefault(), showEvent(s.event, b.bridge)) }, time(s.origin_time))
            : "",
        ),
        el(
          "td",
          {},
          reasons.slice(0, 3).map((r) => el("div", {}, reasonText(r))),
          reasons.length > 3 ? el("div", { class: "sub" }, `and ${reasons.length - 3} more`) : null,
        ),
      );
    }),
  );
  document.getElementById("bridges-empty").hidden = list.items.length > 0;
}

// --- events ------------------------------------------------------------------------------

async function loadEvents() {
  const list = await api("/v1/events?limit=10&order=newest_first");
  const ol = document.getElementById("events");
  ol.replaceChildren(
    ...list.items.map((job) =>
      el(
        "li",
        {
          "data-event": job.id,
          "data-state": job.state,
          class: job.id === state.event ? "selected" : null,
          onclick: () => showEvent(job.id),
        },
        el("div", {}, "posted ", el("strong", {}, time(job.created_at))),
        el("div", { class: "sub" }, `${job.state} · ${job.runs_done} of ${job.runs_total} bridges`),
      ),
    ),
  );
  document.getElementById("events-empty").hidden = list.items.length > 0;
  if (!state.event && list.items.length > 0) await showEvent(list.items[0].id);
}

async function showEvent(id, bridge) {
  state.event = id;
  const event = await api(`/v1/events/${encodeURIComponent(id)}`);
  for (const li of document.querySelectorAll("#events li")) {
    li.classList.toggle("selected", li.dataset.event === id);
  }
  document.getElementById("event-panel").hidden = false;
  document.getElementById("event-title").textContent = time(event.origin_time);
  document.getElementById("event-meta").textContent =
    `${event.event.state}; records ${event.ground_motions.join(", ")}` +
    (event.station ? `; station ${event.station}` : "") +
    (event.delivered ? "; delivered" : "");
  const tabs = document.getElementById("event-bridges");
  const chosen =
    bridge || (event.bridges.some((b) => b.bridge === state.bridge) ? state.bridge : event.bridges[0]?.bridge);
  tabs.replaceChildren(
    ...event.bridges.map((b) =>
      el(
        "button",
        {
          type: "button",
          role: "tab",
          "aria-selected": b.bridge === chosen ? "true" : "false",
          "data-bridge": b.bridge,
          onclick: () => showEvent(id, b.bridge),
        },
        `${b.name} `,
        level(b.outcome?.level || (b.state === "assessed" ? null : b.state)),
      ),
    ),
  );
  state.bridge = chosen;
  const one = event.bridges.find((b) => b.bridge === chosen);
  if (one && one.state === "assessed") {
    const outcome = await api(one.ranking);
    showBridge(outcome);
  } else {
    document.getElementById("riskmap").replaceChildren(
      el("p", { class: "empty" }, one?.outcome?.error || `This bridge is ${one?.state || "not in this event"}.`),
    );
    document.querySelector("#vehicles tbody").replaceChildren();
    document.getElementById("vehicles-count").textContent = "";
  }
}

async function supportsOf(bridge) {
  try {
    return (await api(`/v1/bridges/${encodeURIComponent(bridge)}/service`)).service.supports || [];
  } catch (_) {
    return [];
  }
}

async function showBridge(outcome) {
  document.getElementById("map-title").textContent = `Risk along the deck of ${outcome.name}`;
  const supports = await supportsOf(outcome.bridge);
  document.getElementById("riskmap").replaceChildren(riskMap(outcome, supports));
  const vehicles = outcome.vehicles || [];
  showVehicles(outcome, state.allVehicles ? vehicles.length : VEHICLES_SHOWN);
}

function showVehicles(outcome, shown) {
  const vehicles = outcome.vehicles || [];
  const count = document.getElementById("vehicles-count");
  count.replaceChildren(
    `(${Math.min(vehicles.length, shown)} of ${vehicles.length} on the deck, smallest margin first; ` +
      `${(outcome.off_deck || []).length} off the deck in the window) `,
  );
  if (vehicles.length > shown) {
    count.append(
      el("button", { type: "button", id: "all-vehicles", onclick: () => ((state.allVehicles = true), showVehicles(outcome, vehicles.length)) }, "show all"),
    );
  }
  document.querySelector("#vehicles tbody").replaceChildren(
    ...vehicles.slice(0, shown).map((v, i) =>
      el(
        "tr",
        { "data-label": v.label, class: v.beyond_lane ? "beyond" : null },
        el("td", { class: "num" }, i + 1),
        el("td", {}, v.label),
        el("td", {}, v.vehicle),
        el("td", {}, v.section || ""),
        el("td", { class: "num" }, fixed(v.chainage_at_peak_m, 1)),
        el("td", { class: "num" }, fixed(v.margin_m, 3)),
        el("td", {}, v.beyond_lane ? "yes" : ""),
        el("td", {}, v.sliding ? `from ${fixed(v.sliding_onset_s, 2)} s` : ""),
        el("td", {}, v.lift_off ? "yes" : ""),
      ),
    ),
  );
}

// --- the risk map: margin to the lane limit along the chainage --------------------------

const LEVEL_COLOURS = { normal: "#2e7d32", caution: "#ef6c00", closed: "#c62828" };
const MARKS = [
  { key: "lift_off", name: "a wheel lifted off", colour: "#6a1b9a", shape: "square" },
  { key: "beyond_lane", name: "beyond its lane", colour: "#c62828", shape: "triangle" },
  { key: "sliding", name: "sliding", colour: "#ef6c00", shape: "diamond" },
  { key: null, name: "within its lane", colour: "#1565c0", shape: "circle" },
];

function markOf(v) {
  return MARKS.find((m) => m.key === null || v[m.key]);
}

function marker(shape, x, y, colour) {
  const r = 3.5;
  const attrs = { fill: colour, stroke: "#fff", "stroke-width": 0.6 };
  switch (shape) {
    case "square":
      return svg("rect", { ...attrs, x: x - r, y: y - r, width: 2 * r, height: 2 * r });
    case "triangle":
      return svg("path", { ...attrs, d: `M${x},${y - r - 1}L${x + r + 0.5},${y + r}L${x - r - 0.5},${y + r}Z` });
    case "diamond":
      return svg("path", { ...attrs, d: `M${x},${y - r - 1}L${x + r + 1},${y}L${x},${y + r + 1}L${x - r - 1},${y}Z` });
    default:
      return svg("circle", { ...attrs, cx: x, cy: y, r });
  }
}

/** Ticks at 1, 2 or 5 times a power of ten, about `count` of them over [lo, hi]. */
function ticks(lo, hi, count) {
  const raw = (hi - lo) / count;
  const power = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw);
  const out = [];
  for (let t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) out.push(Number(t.toPrecision(12)));
  return out;
}

function riskMap(outcome, supports) {
  const W = 960, H = 360;
  const pad = { left: 64, right: 16, top: 44, bottom: 78 };
  const plotW = W - pad.left - pad.right, plotH = H - pad.top - pad.bottom;
  const sections = outcome.sections || [];
  const vehicles = outcome.vehicles || [];
  const xs = [
    ...sections.flatMap((s) => [s.from_m, s.to_m]),
    ...vehicles.map((v) => v.chainage_at_peak_m),
  ];
  // Padded by 2 % of the span, so that a marker at a deck end is not cut by the frame.
  const xPad = (Math.max(...xs) - Math.min(...xs)) * 0.02;
  const x0 = Math.min(...xs) - xPad, x1 = Math.max(...xs) + xPad;
  const margins = vehicles.map((v) => v.margin_m);
  // A twentieth of the range beyond the extremes, so that no marker is cut by the frame.
  const lo = Math.min(-0.2, ...margins), hi = Math.max(0.2, ...margins);
  const y0 = lo - (hi - lo) / 20, y1 = hi + (hi - lo) / 20;
  const X = (x) => pad.left + ((x - x0) / (x1 - x0 || 1)) * plotW;
  const Y = (y) => pad.top + (1 - (y - y0) / (y1 - y0 || 1)) * plotH;

  const root = svg("svg", { viewBox: `0 0 ${W} ${H}`, role: "img", "font-family": "DejaVu Sans, sans-serif", "font-size": 11 });
  root.append(svg("title", {}, `Margin to the lane limit along the deck of ${outcome.name}`));
  // Sections: bands, each with a strip of its advice level's colour.
  sections.forEach((s, i) => {
    const a = X(s.from_m), b = X(s.to_m);
    root.append(svg("rect", { x: a, y: pad.top, width: Math.max(b - a, 0), height: plotH, fill: i % 2 ? "#f3f5f7" : "#fbfcfd" }));
    root.append(svg("rect", { x: a, y: pad.top - 8, width: Math.max(b - a - 1, 0), height: 6, fill: LEVEL_COLOURS[s.level] || "#9aa4ad", "data-section": s.name }));
  });
  // Supports: dotted lines, named above the strip where there is room.
  let lastLabel = -Infinity;
  for (const s of supports) {
    const x = X(s.chainage_m);
    if (x < pad.left - 0.5 || x > W - pad.right + 0.5) continue;
    root.append(svg("line", { x1: x, x2: x, y1: pad.top, y2: pad.top + plotH, stroke: "#8a949e", "stroke-dasharray": "2 3", "data-support": s.name }));
    if (x - lastLabel >= 30) {
      root.append(svg("text", { x, y: pad.top - 14, "text-anchor": "middle", fill: "#46505a" }, s.name));
      lastLabel = x;
    }
  }
  // Axes and grid.
  for (const t of ticks(y0, y1, 6)) {
    root.append(svg("line", { x1: pad.left, x2: pad.left + plotW, y1: Y(t), y2: Y(t), stroke: "#e3e7eb" }));
    root.append(svg("text", { x: pad.left - 6, y: Y(t) + 4, "text-anchor": "end", fill: "#46505a" }, t.toFixed(2)));
  }
  for (const t of ticks(x0, x1, 10)) {
    root.append(svg("text", { x: X(t), y: pad.top + plotH + 16, "text-anchor": "middle", fill: "#46505a" }, String(t)));
  }
  root.append(svg("rect", { x: pad.left, y: pad.top, width: plotW, height: plotH, fill: "none", stroke: "#8a949e" }));
  root.append(svg("text", { x: pad.left + plotW / 2, y: pad.top + plotH + 34, "text-anchor": "middle" }, "chainage at the vehicle's peak [m]"));
  root.append(svg("text", { transform: `translate(16 ${pad.top + plotH / 2}) rotate(-90)`, "text-anchor": "middle" }, "margin to the lane limit [m]"));
  // The lane limit: below it a vehicle has left its lane.
  root.append(svg("line", { x1: pad.left, x2: pad.left + plotW, y1: Y(0), y2: Y(0), stroke: "#c62828", "stroke-width": 1.2, "stroke-dasharray": "6 3" }));
  root.append(svg("text", { x: pad.left + plotW - 4, y: Y(0) - 4, "text-anchor": "end", fill: "#c62828" }, "lane limit"));
  // Vehicles, the worst drawn last (on top).
  const points = svg("g", { class: "points" });
  for (const v of [...vehicles].reverse()) {
    const m = markOf(v);
    const node = marker(m.shape, X(v.chainage_at_peak_m), Y(v.margin_m), m.colour);
    node.append(svg("title", {}, `${v.label} (${v.vehicle}): margin ${fixed(v.margin_m, 3)} m in ${v.section || "?"}`));
    points.append(node);
  }
  root.append(points);
  // The legend, below the axis label: it hides nothing.
  const legend = svg("g", { class: "legend" });
  let lx = pad.left;
  const ly = H - 16;
  for (const m of MARKS) {
    legend.append(marker(m.shape, lx + 5, ly - 4, m.colour));
    legend.append(svg("text", { x: lx + 14, y: ly }, m.name));
    lx += 24 + m.name.length * 6.2;
  }
  for (const [name, colour] of Object.entries(LEVEL_COLOURS)) {
    legend.append(svg("rect", { x: lx, y: ly - 9, width: 14, height: 6, fill: colour }));
    legend.append(svg("text", { x: lx + 18, y: ly }, `section ${name}`));
    lx += 30 + (8 + name.length) * 6.2;
  }
  root.append(legend);
  return root;
}

// --- live updates --------------------------------------------------------------------------

function setLive(on) {
  const badge = document.getElementById("live");
  badge.textContent = on ? "live" : "offline";
  badge.classList.toggle("on", on);
  badge.classList.toggle("off", !on);
}

async function connectStream() {
  if (state.stream) state.stream.close();
  let token;
  try {
    token = await api("/v1/stream/tokens", { method: "POST", body: "{}" });
  } catch (_) {
    setLive(false);
    setTimeout(connectStream, 5000);
    return;
  }
  const after = state.lastFeedId === null ? "" : `&after=${state.lastFeedId}`;
  const source = new EventSource(`${token.url}${after}`);
  state.stream = source;
  source.addEventListener("open", () => setLive(true));
  const onEntry = (message) => {
    state.lastFeedId = message.lastEventId || state.lastFeedId;
    refresh();
  };
  source.addEventListener("event.assessed", onEntry);
  source.addEventListener("event.failed", onEntry);
  source.addEventListener("job", (message) => {
    try {
      if (JSON.parse(message.data).kind === "event") loadEvents();
    } catch (_) {
      // A job event that is not JSON: nothing to show.
    }
  });
  // The token expires (the stream then closes): a new one, from where it stopped.
  source.addEventListener("error", () => {
    setLive(false);
    source.close();
    setTimeout(connectStream, 1000);
  });
}

let refreshing = null;
let again = false;
/** Everything again, the newest event shown; a burst of entries becomes one more. */
async function refresh() {
  if (refreshing) {
    again = true;
    return refreshing;
  }
  refreshing = (async () => {
    do {
      again = false;
      await loadBridges();
      state.event = null;
      await loadEvents();
    } while (again);
  })().finally(() => (refreshing = null));
  return refreshing;
}

async function start() {
  document.getElementById("key-form").hidden = true;
  await refresh();
  await connectStream();
}

document.getElementById("key-form").addEventListener("submit", (e) => {
  e.preventDefault();
  state.key = document.getElementById("key").value.trim();
  sessionStorage.setItem(KEY_STORAGE, state.key);
  start().catch((err) => {
    if (!(err instanceof ApiError && err.status === 401)) console.warn(err.message);
  });
});

start().catch((err) => {
  // 401 shows the key form; anything else is worth the console (the test reads it).
  if (!(err instanceof ApiError && err.status === 401)) console.error(err.message);
});
