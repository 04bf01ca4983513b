// granflow live view: the job list, and for the selected job its h map and V_pa history,
// fed by the job's Server-Sent Events stream (GET /v1/jobs/{id}/stream).
//
// The token (when the server wants one) is typed into the page and sent only in the
// Authorization header, never in a URL; that is why the stream is read with fetch() and a
// streaming reader instead of EventSource, which cannot set headers. After a dropped
// connection the stream is reopened with Last-Event-ID set to the last frame drawn, so it
// continues at the next frame. Plain browser JavaScript: no build step, no external files.
"use strict";

(() => {
  const JOBS_PERIOD_MS = 1000;   // job list refresh
  const RETRY_MS = [250, 500, 1000, 2000, 4000];  // reconnection back-off
  const VACUUM_MM = 1.0;         // the paper's h = 1 mm vacuum boundary
  const MAP_MAX = [640, 400];    // largest map on the page, CSS pixels (the image, without the axes)
  const AXES = { left: 44, right: 18, top: 8, bottom: 34 };  // the map's axis margins, px
  const PAGE = 200;              // jobs per request; the list follows the API's Link: rel="next"
  const MAX_JOBS = 2000;         // most jobs listed (10 pages)
  const TERMINAL = new Set(["done", "failed", "cancelled", "interrupted"]);
  // what the map can show: its colour-scale label, the stream's fields it needs (h always, for
  // the vacuum boundary), the factor from the stream's SI unit to the label's, and the values
  const FIELDS = {
    h: { label: "h (mm)", stream: ["h"], unit: 1e3, values: (f) => f.h },
    speed: { label: "speed (m/s)", stream: ["h", "u", "v"], unit: 1,
      values: (f) => f.h.map((_, k) => Math.hypot(f.u[k], f.v[k])) },
    // the DEM's free-surface height (the top of the particles), offered when the run holds it
    surface_height: { label: "surface (mm)", stream: ["h", "surface_height"], unit: 1e3,
      values: (f) => f.surface_height },
  };
  // viridis at 17 equally spaced stops (matplotlib's colour map), interpolated linearly
  const VIRIDIS = [[68, 1, 84], [72, 24, 106], [71, 45, 123], [66, 64, 134], [59, 82, 139],
    [51, 99, 141], [44, 114, 142], [38, 130, 142], [33, 145, 140], [31, 160, 136], [40, 174, 128],
    [63, 188, 115], [94, 201, 98], [132, 212, 75], [173, 220, 48], [216, 226, 25], [253, 231, 37]];
  const LUT = buildLut(256);
  // the same colours as 32-bit RGBA pixels (little-endian: alpha in the top byte)
  const rgba = (r, g, b) => ((255 << 24) | (b << 16) | (g << 8) | r) >>> 0;
  const LUT32 = Uint32Array.from({ length: 256 }, (_, i) => rgba(LUT[3 * i], LUT[3 * i + 1], LUT[3 * i + 2]));
  const GREY = rgba(150, 150, 150), WHITE = rgba(255, 255, 255);

  const state = {
    token: "",
    jobs: [],
    selected: null,     // job id
    grid: null,         // {x, y, solid, nx, ny, obstacles, fields}
    lastIndex: -1,      // last frame drawn (the stream's resume point)
    history: [],        // [[t, V_pa], ...]
    vmax: 1.0,          // top of the colour scale (the field's unit), only grows
    field: "h",         // the map's field (FIELDS)
    inletOff: null,     // time the inlet first turned off, s
    controller: null,   // AbortController of the open stream
    session: 0,         // bumps when another job is selected
  };
  // what the page did, for people and for the browser test
  const stats = { frames: 0, indices: [], renderMs: [], reconnects: 0, resumedFrom: [], ended: null,
    failure: null, jobRequests: 0 };

  const $ = (id) => document.getElementById(id);

  function buildLut(n) {
    const lut = new Uint8ClampedArray(n * 3);
    for (let i = 0; i < n; i++) {
      const s = (i / (n - 1)) * (VIRIDIS.length - 1);
      const j = Math.min(Math.floor(s), VIRIDIS.length - 2);
      const f = s - j;
      for (let c = 0; c < 3; c++) lut[3 * i + c] = VIRIDIS[j][c] + f * (VIRIDIS[j + 1][c] - VIRIDIS[j][c]);
    }
    return lut;
  }

  function say(text, isError = false) {
    const m = $("message");
    m.textContent = text;
    m.className = isError ? "error" : "";
  }

  function headers(extra = {}) {
    const h = { ...extra };
    if (state.token) h.Authorization = `Bearer ${state.token}`;
    return h;
  }

  async function request(path) {
    const response = await fetch(path, { headers: headers(), cache: "no-store" });
    if (response.status === 401) throw new Error("the server wants an API token (wrong or missing)");
    if (!response.ok) {
      const body = await response.json().catch(() => ({}));
      const error = new Error(`${path}: ${response.status} ${JSON.stringify(body.detail ?? "")}`);
      error.status = response.status;
      error.detail = typeof body.detail === "string" ? body.detail : JSON.stringify(body.detail ?? "");
      throw error;
    }
    return response;
  }

  async function api(path) {
    return (await request(path)).json();
  }

  // The URL of a listing's next page, from its Link: <...>; rel="next" header (null: the last page).
  function nextPage(response) {
    const match = /<([^>]+)>\s*;\s*rel="?next"?/.exec(response.headers.get("Link") || "");
    return match ? match[1] : null;
  }

  // -- arrays as the server encodes them: {shape, dtype, data: base64 little-endian} --------
  function decodeArray(enc) {
    let bytes;
    if (Uint8Array.fromBase64) bytes = Uint8Array.fromBase64(enc.data);
    else {
      const raw = atob(enc.data);
      bytes = new Uint8Array(raw.length);
      for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    }
    const types = { "<f4": Float32Array, "<f8": Float64Array, "|b1": Uint8Array, "|u1": Uint8Array,
      "<i4": Int32Array, "<i8": BigInt64Array };
    const Type = types[enc.dtype];
    if (!Type) throw new Error(`unsupported array dtype ${enc.dtype}`);
    return { shape: enc.shape, values: new Type(bytes.buffer) };
  }

  // -- job list ----------------------------------------------------------------------------
  // Every job, newest first as the API lists them, page after page (at most MAX_JOBS).
  async function refreshJobs() {
    try {
      const jobs = [];
      let url = `/v1/jobs?limit=${PAGE}`;
      while (url && jobs.length < MAX_JOBS) {
        const response = await request(url);
        stats.jobRequests += 1;
        jobs.push(...(await response.json()).jobs);
        url = nextPage(response);
      }
      state.jobs = jobs;
      renderJobs();
      if (!$("message").classList.contains("error") || $("message").textContent.includes("token")) say("");
    } catch (error) {
      say(error.message, true);
    }
  }

  // Rows are kept per job and updated in place (a click never lands on a replaced row).
  const rows = new Map();

  function renderJobs() {
    const body = document.querySelector("#jobs tbody");
    const order = state.jobs.map((job) => {
      let row = rows.get(job.id);
      if (!row) {
        row = document.createElement("tr");
        row.dataset.jobId = job.id;
        for (let c = 0; c < 5; c++) row.append(document.createElement("td"));
        row.children[0].title = job.id;
        row.addEventListener("click", () => select(job.id));
        rows.set(job.id, row);
      }
      const texts = [job.id.slice(0, 8), job.scene, job.solver ?? "?", job.status, `${Math.round(100 * job.progress)} %`];
      texts.forEach((text, c) => {
        if (row.children[c].textContent !== text) row.children[c].textContent = text;
      });
      row.children[3].className = `status-${job.status}`;
      row.className = job.id === state.selected ? "selected" : "";
      return row;
    });
    const listed = new Set(state.jobs.map((job) => job.id));
    for (const [id, row] of rows) {
      if (!listed.has(id)) {
        row.remove();
        rows.delete(id);
      }
    }
    order.forEach((row, i) => {
      if (body.children[i] !== row) body.insertBefore(row, body.children[i] || null);
    });
  }

  // -- following one job ---------------------------------------------------------------------
  async function select(jobId) {
    if (state.controller) state.controller.abort();
    state.session += 1;
    Object.assign(state, { selected: jobId, grid: null, lastIndex: -1, history: [], vmax: 1.0, inletOff: null });
    Object.assign(stats, { frames: 0, indices: [], renderMs: [], reconnects: 0, resumedFrom: [], ended: null,
      failure: null });
    say("");
    renderJobs();
    const job = state.jobs.find((j) => j.id === jobId);
    $("view-title").textContent = `Job ${jobId}` + (job ? `: ${job.scene} (${job.solver})` : "");
    $("frame-info").textContent = "waiting for the first frame";
    drawHistory();
    follow(state.session, jobId);
  }

  // The job's grid; null when another job was selected meanwhile or the job ended without a
  // run file (then its reason, the 409's detail, is shown and nothing more is asked).
  async function loadGrid(session, jobId) {
    while (session === state.session) {
      try {
        const grid = await api(`/v1/jobs/${jobId}/grid`);
        const x = decodeArray(grid.x).values, y = decodeArray(grid.y).values;
        const solid = decodeArray(grid.solid);
        return { x, y, solid: solid.values, ny: solid.shape[0], nx: solid.shape[1],
          obstacles: grid.obstacles ?? [], fields: grid.fields ?? ["h", "u", "v"] };
      } catch (error) {
        if (error.status !== 409) throw error;  // 409: not started yet, or ended without a run file
        const job = await api(`/v1/jobs/${jobId}`);
        if (session !== state.session) return null;
        if (TERMINAL.has(job.status)) {
          stats.failure = error.detail;
          $("frame-info").textContent = `job ${job.status}: ${error.detail}`;
          $("frame-info").className = "failure";
          return null;
        }
        await sleep(500);
      }
    }
    return null;
  }

  async function follow(session, jobId) {
    let attempt = 0;
    $("frame-info").className = "";
    while (session === state.session) {
      try {
        if (!state.grid) {
          const grid = await loadGrid(session, jobId);
          if (!grid || session !== state.session) return;  // another job's loop never touches this one's grid
          state.grid = grid;
          offerFields(grid);
          sizeMap(grid);
        }
        const finished = await readStream(session, jobId);
        if (finished) return;
        attempt = 0;  // the stream closed without an end event: reconnect at once
      } catch (error) {
        if (session !== state.session) return;
        if (error.name !== "AbortError") say(`stream: ${error.message}; reconnecting`, true);
        await sleep(RETRY_MS[Math.min(attempt, RETRY_MS.length - 1)]);
        attempt += 1;
      }
      if (session !== state.session) return;
      stats.reconnects += 1;
    }
  }

  // Read the SSE stream until it ends (true) or drops (false or a thrown error).
  async function readStream(session, jobId) {
    const controller = new AbortController();
    state.controller = controller;
    const extra = { Accept: "text/event-stream" };
    if (state.lastIndex >= 0) {
      extra["Last-Event-ID"] = String(state.lastIndex);
      stats.resumedFrom.push(state.lastIndex);
    }
    const fields = FIELDS[state.field].stream.map((f) => `fields=${f}`).join("&");
    const response = await fetch(`/v1/jobs/${jobId}/stream?${fields}`,
      { headers: headers(extra), signal: controller.signal, cache: "no-store" });
    if (response.status === 401) throw new Error("the server wants an API token (wrong or missing)");
    if (!response.ok) throw new Error(`stream answered ${response.status}`);
    const reader = response.body.getReader();
    const decoder = new TextDecoder();
    let buffer = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) return false;
      buffer += decoder.decode(value, { stream: true });
      const blocks = buffer.split(/\r?\n\r?\n/);
      buffer = blocks.pop();
      for (const block of blocks) {
        if (session !== state.session) return true;
        const event = parseEvent(block);
        if (event.type === "frame") onFrame(JSON.parse(event.data));
        else if (event.type === "end") {
          onEnd(JSON.parse(event.data));
          return true;
        }
      }
    }
  }

  function parseEvent(block) {
    const event = { type: "message", data: "", id: null };
    const data = [];
    for (const line of block.split(/\r?\n/)) {
      if (!line || line.startsWith(":")) continue;
      const colon = line.indexOf(":");
      const field = colon < 0 ? line : line.slice(0, colon);
      const value = colon < 0 ? "" : line.slice(colon + 1).replace(/^ /, "");
      if (field === "event") event.type = value;
      else if (field === "data") data.push(value);
      else if (field === "id") event.id = value;
    }
    event.data = data.join("\n");
    return event;
  }

  function onFrame(frame) {
    if (frame.index <= state.lastIndex) return;  // never draw a frame twice
    const start = performance.now();
    drawFrame(frame);
    stats.renderMs.push(performance.now() - start);
    stats.frames += 1;
    stats.indices.push(frame.index);
    state.lastIndex = frame.index;
    if (frame.V_pa !== null) state.history.push([frame.t, frame.V_pa]);
    if (!frame.inlet && state.inletOff === null) state.inletOff = frame.t;
    drawHistory();
    const vpa = frame.V_pa === null ? "n/a" : frame.V_pa.toFixed(3);
    $("frame-info").textContent =
      `frame ${frame.index}, t = ${frame.t.toFixed(3)} s, V_pa = ${vpa} m/s, inlet ${frame.inlet ? "on" : "off"}`;
  }

  function onEnd(end) {
    stats.ended = end;
    const error = end.error ? `: ${end.error}` : "";
    $("frame-info").textContent += `; job ${end.status} after ${end.frames} frames${error}`;
  }

  // -- drawing -----------------------------------------------------------------------------
  const offscreen = document.createElement("canvas");

  // Ticks at a round step (1, 2 or 5 x 10^n) covering [lo, hi]; the decimals that step needs.
  function ticks(lo, hi, count) {
    const raw = (hi - lo) / count;
    const power = 10 ** Math.floor(Math.log10(raw));
    const step = [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw);
    const values = [];
    for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step) values.push(v);
    return { values, digits: Math.max(0, -Math.floor(Math.log10(step) + 1e-9)) };
  }

  // v rounded up to a half of its decade (82 -> 85, 1.3 -> 1.5); 0 stays 0.
  function roundUp(v) {
    if (!(v > 0)) return 0;
    const power = 10 ** Math.floor(Math.log10(v));
    return Math.ceil(2 * v / power - 1e-9) * power / 2;
  }

  // The selector offers the fields this run can stream (surface_height: DEM runs); a field
  // the run lacks falls back to h.
  function offerFields(grid) {
    for (const option of $("field").options) {
      const ok = FIELDS[option.value].stream.every((f) => grid.fields.includes(f));
      option.hidden = option.disabled = !ok;
      if (!ok && state.field === option.value) state.field = "h";
    }
    $("field").value = state.field;
  }

  function sizeMap(grid) {
    const map = $("h-map");
    const scale = Math.min(MAP_MAX[0] / grid.nx, MAP_MAX[1] / grid.ny);
    const width = Math.max(grid.nx, Math.round(grid.nx * scale));
    const height = Math.max(grid.ny, Math.round(grid.ny * scale));
    map.width = width + AXES.left + AXES.right;
    map.height = height + AXES.top + AXES.bottom;
    state.plot = { width, height };
    $("h-scale").height = map.height;
    offscreen.width = grid.nx;
    offscreen.height = grid.ny;
    drawMapAxes(grid);
    state.obstaclePaths = obstaclePaths(grid);
    state.obstacleShape = new Path2D();  // the outlines as one path, built once per job
    for (const path of state.obstaclePaths) {
      path.forEach(([x, y], i) => (i ? state.obstacleShape.lineTo(x, y) : state.obstacleShape.moveTo(x, y)));
      state.obstacleShape.closePath();
    }
  }

  // The map's edges in mm (cell edges: the first and last centres -+ half a cell).
  function mapEdges(grid) {
    const half = (a) => (a.length > 1 ? (a[1] - a[0]) / 2 : 0.5e-3);
    return { x0: (grid.x[0] - half(grid.x)) * 1e3, x1: (grid.x[grid.nx - 1] + half(grid.x)) * 1e3,
      y0: (grid.y[0] - half(grid.y)) * 1e3, y1: (grid.y[grid.ny - 1] + half(grid.y)) * 1e3 };
  }

  // Each obstacle's outline in canvas pixels, [[px, py], ...] (a cylinder as a 96-gon): the
  // shapes the grid reports, drawn over the map's obstacle cells.
  function obstaclePaths(grid) {
    const { width, height } = state.plot;
    const { x0, x1, y0, y1 } = mapEdges(grid);
    const px = ([x, y]) => [AXES.left + width * (x * 1e3 - x0) / (x1 - x0),
      AXES.top + height - height * (y * 1e3 - y0) / (y1 - y0)];
    return grid.obstacles.map((ob) => {
      if (ob.shape === "polygon") return ob.vertices.map(px);
      const r = ob.diameter / 2;
      return Array.from({ length: 96 }, (_, i) => px([ob.center[0] + r * Math.cos(i * Math.PI / 48),
        ob.center[1] + r * Math.sin(i * Math.PI / 48)]));
    });
  }

  function drawObstacles(ctx) {
    const { width, height } = state.plot;
    ctx.save();
    ctx.beginPath();
    ctx.rect(AXES.left, AXES.top, width, height);
    ctx.clip();
    ctx.fillStyle = "#999";
    ctx.fill(state.obstacleShape);
    ctx.strokeStyle = "#000";
    ctx.lineWidth = 1;
    ctx.stroke(state.obstacleShape);
    ctx.restore();
  }

  // x and y in mm along the map's edges (cell edges: centres -+ half a cell), drawn once per job.
  function drawMapAxes(grid) {
    const ctx = $("h-map").getContext("2d");
    const { width, height } = state.plot;
    const { x0, x1, y0, y1 } = mapEdges(grid);
    ctx.clearRect(0, 0, ctx.canvas.width, ctx.canvas.height);
    ctx.fillStyle = "#222";
    ctx.strokeStyle = "#222";
    ctx.font = "11px sans-serif";
    ctx.textAlign = "center";
    const tx = ticks(x0, x1, 6);
    for (const v of tx.values) {
      const px = AXES.left + width * (v - x0) / (x1 - x0);
      ctx.fillRect(px, AXES.top + height, 1, 4);
      ctx.fillText(v.toFixed(tx.digits), px, AXES.top + height + 15);
    }
    ctx.fillText("x (mm)", AXES.left + width / 2, AXES.top + height + 29);
    ctx.textAlign = "right";
    const ty = ticks(y0, y1, 4);
    for (const v of ty.values) {
      const py = AXES.top + height - height * (v - y0) / (y1 - y0);
      ctx.fillRect(AXES.left - 4, py, 4, 1);
      ctx.fillText(v.toFixed(ty.digits), AXES.left - 6, py + 4);
    }
    ctx.save();
    ctx.translate(10, AXES.top + height / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center";
    ctx.fillText("y (mm)", 0, 0);
    ctx.restore();
    ctx.textAlign = "left";
  }

  // One frame of the chosen field onto the map: colour on a scale that only grows, obstacle
  // cells grey, cells at the h = 1 mm vacuum boundary white, y up (one 32-bit write per
  // pixel); then the obstacles' shapes over their cells.
  function drawFrame(frame) {
    const grid = state.grid;
    if (!grid) return;
    const spec = FIELDS[state.field];
    const f = {};
    for (const name of spec.stream) f[name] = decodeArray(frame.fields[name]).values;
    const h = f.h, values = spec.values(f), unit = spec.unit;
    const { nx, ny, solid } = grid;
    const n = nx * ny;
    if (!state.wet || state.wet.length !== n) state.wet = new Uint8Array(n);
    const wet = state.wet, vac = VACUUM_MM * 1e-3;
    let top = 0;
    for (let k = 0; k < n; k++) {
      wet[k] = h[k] >= vac ? 1 : 0;
      if (values[k] > top && !solid[k]) top = values[k];
    }
    const vmax = Math.max(state.vmax, roundUp(top * unit));
    state.vmax = vmax;
    if (!state.image || state.image.width !== nx || state.image.height !== ny) state.image = new ImageData(nx, ny);
    const px = new Uint32Array(state.image.data.buffer);
    const toIndex = 255 * unit / vmax;
    for (let j = 0; j < ny; j++) {
      const row = (ny - 1 - j) * nx - j * nx;  // pixel = row + k: image rows run downwards, y upwards
      const last = j + 1 < ny;
      for (let k = j * nx, end = k + nx; k < end; k++) {
        if (solid[k]) {
          px[row + k] = GREY;
          continue;
        }
        const w = wet[k];
        if ((k + 1 < end && w !== wet[k + 1] && !solid[k + 1]) || (last && w !== wet[k + nx] && !solid[k + nx])) {
          px[row + k] = WHITE;
          continue;
        }
        const c = values[k] * toIndex;
        px[row + k] = LUT32[c >= 255 ? 255 : c > 0 ? (c + 0.5) | 0 : 0];
      }
    }
    offscreen.getContext("2d").putImageData(state.image, 0, 0);
    const ctx = $("h-map").getContext("2d");
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(offscreen, AXES.left, AXES.top, state.plot.width, state.plot.height);
    drawObstacles(ctx);
    drawScale(vmax, spec.label);
  }

  function drawScale(vmax, label) {
    const canvas = $("h-scale");
    const key = `${vmax} ${label} ${canvas.height}`;
    if (state.scaleKey === key) return;  // unchanged: the scale stays as drawn
    state.scaleKey = key;
    const ctx = canvas.getContext("2d");
    const top = AXES.top, bottom = canvas.height - AXES.bottom, left = 8, width = 18;
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    for (let y = top; y <= bottom; y++) {
      const c = 3 * Math.round(255 * (bottom - y) / (bottom - top));
      ctx.fillStyle = `rgb(${LUT[c]},${LUT[c + 1]},${LUT[c + 2]})`;
      ctx.fillRect(left, y, width, 1);
    }
    ctx.fillStyle = "#222";
    ctx.font = "11px sans-serif";
    const { values, digits } = ticks(0, vmax, 4);
    if (vmax - values[values.length - 1] > 0.25 * (values[1] - values[0])) values.push(vmax);  // label the top
    for (const v of values) {
      const y = bottom - (bottom - top) * v / vmax;
      ctx.fillText(v.toFixed(digits), left + width + 4, y + 4);
    }
    ctx.fillText(label, left, canvas.height - 6);
  }

  function drawHistory() {
    const canvas = $("v-pa");
    const ctx = canvas.getContext("2d");
    const W = canvas.width, H = canvas.height, L = 50, R = 12, T = 12, B = 32;
    ctx.clearRect(0, 0, W, H);
    const job = state.jobs.find((j) => j.id === state.selected);
    const tEnd = job && job.t_end != null ? job.t_end : Math.max(1e-9, ...state.history.map((p) => p[0]));
    const vTop = Math.max(0.1, ...state.history.map((p) => p[1])) * 1.1;
    const X = (t) => L + (W - L - R) * t / tEnd, Y = (v) => H - B - (H - T - B) * v / vTop;
    ctx.strokeStyle = "#888";
    ctx.strokeRect(L, T, W - L - R, H - T - B);
    ctx.fillStyle = "#222";
    ctx.font = "11px sans-serif";
    const tt = ticks(0, tEnd, 5), tv = ticks(0, vTop, 4);
    for (const t of tt.values) ctx.fillText(t.toFixed(tt.digits), X(t) - 10, H - B + 14);
    for (const v of tv.values) ctx.fillText(v.toFixed(tv.digits), 8, Y(v) + 4);
    ctx.fillText("t (s)", W / 2, H - 4);
    ctx.fillText("V_pa (m/s)", L + 6, T + 12);
    if (state.inletOff !== null) {
      ctx.strokeStyle = "#777";
      ctx.setLineDash([5, 4]);
      ctx.beginPath();
      ctx.moveTo(X(state.inletOff), T);
      ctx.lineTo(X(state.inletOff), H - B);
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillText("inlet off", X(state.inletOff) + 4, T + 24);
    }
    if (!state.history.length) return;
    ctx.strokeStyle = "#ff7f0e";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    state.history.forEach(([t, v], i) => (i ? ctx.lineTo(X(t), Y(v)) : ctx.moveTo(X(t), Y(v))));
    ctx.stroke();
    const [t, v] = state.history[state.history.length - 1];
    ctx.fillStyle = "#1f77b4";
    ctx.beginPath();
    ctx.arc(X(t), Y(v), 3.5, 0, 2 * Math.PI);
    ctx.fill();
  }

  function sleep(ms) {
    return new Promise((resolve) => setTimeout(resolve, ms));
  }

  // Time the drawing of a synthetic nx x ny frame (1 mm cells) with a cylinder and a wedge,
  // from its encoded form as the stream sends it (base64 decoding, colouring, drawing the
  // obstacles); returns the times in ms. The map is redrawn by the next streamed frame.
  function benchmarkRender(nx, ny, repeats) {
    const saved = { grid: state.grid, vmax: state.vmax, plot: state.plot, field: state.field,
      obstaclePaths: state.obstaclePaths, obstacleShape: state.obstacleShape };
    state.field = "h";
    const X = 1e-3 * nx, Y = 1e-3 * ny;
    const obstacles = [{ shape: "cylinder", center: [0.3 * X, 0.5 * Y], diameter: 0.2 * Y },
      { shape: "polygon", vertices: [[0.6 * X, 0.5 * Y], [0.8 * X, 0.3 * Y], [0.8 * X, 0.7 * Y]] }];
    state.grid = { nx, ny, solid: new Uint8Array(nx * ny), x: new Float64Array(nx).map((_, i) => 1e-3 * i),
      y: new Float64Array(ny).map((_, j) => 1e-3 * j), obstacles, fields: ["h", "u", "v"] };
    sizeMap(state.grid);
    const h = new Float32Array(nx * ny);
    const times = [];
    for (let r = 0; r < repeats; r++) {
      for (let k = 0; k < h.length; k++) h[k] = 0.015 * (1 + Math.sin(0.05 * k + r));
      const bytes = new Uint8Array(h.buffer);
      let raw = "";
      for (let i = 0; i < bytes.length; i++) raw += String.fromCharCode(bytes[i]);
      const frame = { fields: { h: { shape: [ny, nx], dtype: "<f4", data: btoa(raw) } } };
      const start = performance.now();
      drawFrame(frame);
      times.push(performance.now() - start);
    }
    Object.assign(state, saved);
    if (state.grid) sizeMap(state.grid);
    return times;
  }

  function chooseField(field) {
    if (!FIELDS[field]) throw new Error(`unknown field ${field}`);
    state.field = field;
    if (state.selected) select(state.selected);  // the stream again, with the fields this map needs
  }

  $("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    state.token = $("token").value.trim();
    refreshJobs();
    if (state.selected) select(state.selected);
  });
  $("field").addEventListener("change", (event) => chooseField(event.target.value));

  // for the browser test and the console: what has happened, and a way to drop the stream
  window.granflowLive = {
    stats,
    select,
    chooseField,
    benchmarkRender,
    inletOff: () => state.inletOff,
    obstaclePaths: () => state.obstaclePaths,
    dropStream: () => state.controller && state.controller.abort(),
  };

  drawScale(1.0, FIELDS[state.field].label);
  drawHistory();
  refreshJobs();
  setInterval(refreshJobs, JOBS_PERIOD_MS);
})();
