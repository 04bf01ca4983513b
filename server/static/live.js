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
  const MAP_MAX = [640, 400];    // largest h map on the page, CSS pixels
  // viridis at 17 equally spaced stops (matplotlib's colour map), interpolated linearly
  const VIRIDIS = [[68, 1, 84], [72, 24, 106], [71, 45, 123], [66, 64, 134], [59, 82, 139],
    [51, 99, 141], [44, 114, 142], [38, 130, 142], [33, 145, 140], [31, 160, 136], [40, 174, 128],
    [63, 188, 115], [94, 201, 98], [132, 212, 75], [173, 220, 48], [216, 226, 25], [253, 231, 37]];
  const LUT = buildLut(256);

  const state = {
    token: "",
    jobs: [],
    selected: null,     // job id
    grid: null,         // {x, y, solid, nx, ny}
    lastIndex: -1,      // last frame drawn (the stream's resume point)
    history: [],        // [[t, V_pa], ...]
    vmaxMm: 1.0,
    controller: null,   // AbortController of the open stream
    session: 0,         // bumps when another job is selected
  };
  // what the page did, for people and for the browser test
  const stats = { frames: 0, indices: [], renderMs: [], reconnects: 0, resumedFrom: [], ended: null };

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

  async function api(path) {
    const response = await fetch(path, { headers: headers(), cache: "no-store" });
    if (response.status === 401) throw new Error("the server wants an API token (wrong or missing)");
    if (!response.ok) {
      const body = await response.json().catch(() => ({}));
      const error = new Error(`${path}: ${response.status} ${JSON.stringify(body.detail ?? "")}`);
      error.status = response.status;
      throw error;
    }
    return response.json();
  }

  // -- arrays as the server encodes them: {shape, dtype, data: base64 little-endian} --------
  function decodeArray(enc) {
    const raw = atob(enc.data);
    const bytes = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    const types = { "<f4": Float32Array, "<f8": Float64Array, "|b1": Uint8Array, "|u1": Uint8Array,
      "<i4": Int32Array, "<i8": BigInt64Array };
    const Type = types[enc.dtype];
    if (!Type) throw new Error(`unsupported array dtype ${enc.dtype}`);
    return { shape: enc.shape, values: new Type(bytes.buffer) };
  }

  // -- job list ----------------------------------------------------------------------------
  async function refreshJobs() {
    try {
      const { jobs } = await api("/v1/jobs?limit=200");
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
    const order = state.jobs.slice().reverse().map((job) => {
      let row = rows.get(job.id);
      if (!row) {
        row = document.createElement("tr");
        row.dataset.jobId = job.id;
        for (let c = 0; c < 5; c++) row.append(document.createElement("td"));
        row.children[0].title = job.id;
        row.addEventListener("click", () => select(job.id));
        rows.set(job.id, row);
      }
      const texts = [job.id.slice(0, 8), job.scene, job.solver, job.status, `${Math.round(100 * job.progress)} %`];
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
    Object.assign(state, { selected: jobId, grid: null, lastIndex: -1, history: [], vmaxMm: 1.0 });
    Object.assign(stats, { frames: 0, indices: [], renderMs: [], reconnects: 0, resumedFrom: [], ended: null });
    renderJobs();
    const job = state.jobs.find((j) => j.id === jobId);
    $("view-title").textContent = `Job ${jobId}` + (job ? `: ${job.scene} (${job.solver})` : "");
    $("frame-info").textContent = "waiting for the first frame";
    follow(state.session);
  }

  async function loadGrid(session) {
    while (session === state.session) {
      try {
        const grid = await api(`/v1/jobs/${state.selected}/grid`);
        const x = decodeArray(grid.x).values, y = decodeArray(grid.y).values;
        const solid = decodeArray(grid.solid);
        return { x, y, solid: solid.values, ny: solid.shape[0], nx: solid.shape[1] };
      } catch (error) {
        if (error.status !== 409) throw error;  // 409: the job has not started yet
        await sleep(500);
      }
    }
    return null;
  }

  async function follow(session) {
    let attempt = 0;
    while (session === state.session) {
      try {
        if (!state.grid) {
          state.grid = await loadGrid(session);
          if (!state.grid) return;
          sizeMap(state.grid);
        }
        const finished = await readStream(session);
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
  async function readStream(session) {
    const controller = new AbortController();
    state.controller = controller;
    const extra = { Accept: "text/event-stream" };
    if (state.lastIndex >= 0) {
      extra["Last-Event-ID"] = String(state.lastIndex);
      stats.resumedFrom.push(state.lastIndex);
    }
    const response = await fetch(`/v1/jobs/${state.selected}/stream?fields=h`,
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

  function sizeMap(grid) {
    const map = $("h-map");
    const scale = Math.min(MAP_MAX[0] / grid.nx, MAP_MAX[1] / grid.ny);
    map.width = Math.max(grid.nx, Math.round(grid.nx * scale));
    map.height = Math.max(grid.ny, Math.round(grid.ny * scale));
    $("h-scale").height = map.height;
    offscreen.width = grid.nx;
    offscreen.height = grid.ny;
  }

  // h (m) of one frame onto the map: colour in mm on a scale that only grows, obstacle
  // cells grey, cells at the h = 1 mm vacuum boundary white; y up.
  function drawFrame(frame) {
    const grid = state.grid;
    const h = decodeArray(frame.fields.h).values;
    const { nx, ny, solid } = grid;
    let hmax = 0;
    for (let i = 0; i < h.length; i++) if (!solid[i] && h[i] > hmax) hmax = h[i];
    const vmax = Math.max(state.vmaxMm, Math.ceil(hmax * 1e3 / 5) * 5);
    state.vmaxMm = vmax;
    const image = new ImageData(nx, ny);
    const px = image.data;
    const toIndex = 255 / (vmax * 1e-3);
    const vac = VACUUM_MM * 1e-3;
    for (let j = 0; j < ny; j++) {
      const row = (ny - 1 - j) * nx;  // image rows run downwards, y upwards
      for (let i = 0; i < nx; i++) {
        const k = j * nx + i;
        const o = 4 * (row + i);
        px[o + 3] = 255;
        if (solid[k]) {
          px[o] = px[o + 1] = px[o + 2] = 150;
          continue;
        }
        const wet = h[k] >= vac;
        const edge = (i + 1 < nx && !solid[k + 1] && (h[k + 1] >= vac) !== wet) ||
          (j + 1 < ny && !solid[k + nx] && (h[k + nx] >= vac) !== wet);
        if (edge) {
          px[o] = px[o + 1] = px[o + 2] = 255;
          continue;
        }
        const c = 3 * Math.min(255, Math.max(0, Math.round(h[k] * toIndex)));
        px[o] = LUT[c];
        px[o + 1] = LUT[c + 1];
        px[o + 2] = LUT[c + 2];
      }
    }
    offscreen.getContext("2d").putImageData(image, 0, 0);
    const map = $("h-map");
    const ctx = map.getContext("2d");
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(offscreen, 0, 0, map.width, map.height);
    drawScale(vmax);
  }

  function drawScale(vmaxMm) {
    const canvas = $("h-scale");
    const ctx = canvas.getContext("2d");
    const top = 10, bottom = canvas.height - 24, left = 8, width = 18;
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    for (let y = top; y <= bottom; y++) {
      const c = 3 * Math.round(255 * (bottom - y) / (bottom - top));
      ctx.fillStyle = `rgb(${LUT[c]},${LUT[c + 1]},${LUT[c + 2]})`;
      ctx.fillRect(left, y, width, 1);
    }
    ctx.fillStyle = "#222";
    ctx.font = "11px sans-serif";
    for (let s = 0; s <= 4; s++) {
      const v = vmaxMm * s / 4;
      const y = bottom - (bottom - top) * s / 4;
      ctx.fillText(v.toFixed(v < 10 ? 1 : 0), left + width + 4, y + 4);
    }
    ctx.fillText("h (mm)", left, canvas.height - 6);
  }

  function drawHistory() {
    const canvas = $("v-pa");
    const ctx = canvas.getContext("2d");
    const W = canvas.width, H = canvas.height, L = 50, R = 12, T = 12, B = 32;
    ctx.clearRect(0, 0, W, H);
    const job = state.jobs.find((j) => j.id === state.selected);
    const tEnd = job ? job.t_end : Math.max(1e-9, ...state.history.map((p) => p[0]));
    const vTop = Math.max(0.1, ...state.history.map((p) => p[1])) * 1.1;
    const X = (t) => L + (W - L - R) * t / tEnd, Y = (v) => H - B - (H - T - B) * v / vTop;
    ctx.strokeStyle = "#888";
    ctx.strokeRect(L, T, W - L - R, H - T - B);
    ctx.fillStyle = "#222";
    ctx.font = "11px sans-serif";
    for (let s = 0; s <= 4; s++) {
      ctx.fillText((tEnd * s / 4).toFixed(2), X(tEnd * s / 4) - 10, H - B + 14);
      ctx.fillText((vTop * s / 4).toFixed(2), 8, Y(vTop * s / 4) + 4);
    }
    ctx.fillText("t (s)", W / 2, H - 4);
    ctx.fillText("V_pa (m/s)", L + 6, T + 12);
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

  // Time the drawing of a synthetic nx x ny frame, from its encoded form as the stream sends it
  // (base64 decoding, colouring, drawing); returns the times in ms. The map is redrawn by the
  // next streamed frame.
  function benchmarkRender(nx, ny, repeats) {
    const saved = { grid: state.grid, vmaxMm: state.vmaxMm };
    state.grid = { nx, ny, solid: new Uint8Array(nx * ny), x: null, y: null };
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

  $("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    state.token = $("token").value.trim();
    refreshJobs();
    if (state.selected) select(state.selected);
  });

  // for the browser test and the console: what has happened, and a way to drop the stream
  window.granflowLive = {
    stats,
    select,
    benchmarkRender,
    dropStream: () => state.controller && state.controller.abort(),
  };

  drawScale(1.0);
  drawHistory();
  refreshJobs();
  setInterval(refreshJobs, JOBS_PERIOD_MS);
})();
