// wgpu-tex's web executor: replays an exported frame plan with the browser's WebGPU.
//
// The page embeds the plan (JSON: passes in order, with the WebGPU descriptors each
// needs) and one binary blob (base64). Each pass kind has a step here, as the Python
// executor has; nothing here knows a technique: pipelines, bindings and uniforms come
// from the plan. Textures, meshes and generated geometry are made once; every frame
// writes the uniforms (repacked from the layouts the plan describes when the view
// changes: trackball, zoom), records the draws, resolves, and shows the frame on a
// WebGPU canvas, or where that is unavailable copies it back into a 2D canvas.
// document.documentElement.dataset.ready is "1" once the first frame is on screen,
// "error" on a failure (with the message shown on the page).
(function () {
  "use strict";
  const root = document.documentElement;
  const statusLine = document.getElementById("wgpu-tex-status");
  const api = (window.wgpuTex = { ready: false });

  function show(message) {
    statusLine.textContent = message;
    statusLine.hidden = false;
  }
  function fail(message) {
    root.dataset.ready = "error";
    api.error = String(message);
    show(String(message));
  }

  function decodeBase64(text) {
    const bin = atob(text);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  function encodeBase64(bytes) {
    let s = "";
    for (let i = 0; i < bytes.length; i += 0x8000)
      s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    return btoa(s);
  }

  // -- small linear algebra (row-major 3x3 and 4x4 as nested arrays) -------------------
  function matmul(a, b) {
    return a.map((row) => b[0].map((_, j) => row.reduce((s, v, k) => s + v * b[k][j], 0)));
  }
  function transpose(a) { return a[0].map((_, j) => a.map((row) => row[j])); }
  function apply3(m, v) { return m.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]); }
  function columnMajor(m) { return transpose(m).flat(); }

  function projection(cam, distance, halfHeight) {
    const far = distance + 1.5 * cam.radius;
    const near = Math.max(distance - 1.5 * cam.radius, far * 1e-4);
    const P = [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]];
    if (cam.projection === "ortho") {
      P[0][0] = 1 / (halfHeight * cam.aspect); P[1][1] = 1 / halfHeight;
      P[2][2] = 1 / (near - far); P[2][3] = near / (near - far); P[3][3] = 1;
    } else {
      const f = 1 / Math.tan((cam.fovy * Math.PI) / 180 / 2);
      P[0][0] = f / cam.aspect; P[1][1] = f;
      P[2][2] = far / (near - far); P[2][3] = (near * far) / (near - far); P[3][2] = -1;
    }
    return P;
  }

  // The trackball of the viewer (wgpu_tex/apps/viewer_state.py): a point on the ball
  // for a pointer position, and the smallest rotation between two such points.
  function ballPoint(x, y, w, h) {
    const s = Math.max(Math.min(w, h), 1) / 2;
    const px = (x - w / 2) / s, py = (h / 2 - y) / s, r2 = px * px + py * py;
    const pz = r2 <= 0.5 ? Math.sqrt(1 - r2) : 0.5 / Math.sqrt(r2);
    const n = Math.hypot(px, py, pz);
    return [px / n, py / n, pz / n];
  }
  function rotationBetween(a, b) {
    const axis = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    const s = Math.hypot(...axis), c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    if (s < 1e-12) return [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
    const [x, y, z] = axis.map((v) => v / s), t = Math.atan2(s, c);
    const K = [[0, -z, y], [z, 0, -x], [-y, x, 0]], KK = matmul(K, K);
    const st = Math.sin(t), ct = 1 - Math.cos(t);
    return [0, 1, 2].map((i) => [0, 1, 2].map((j) => (i === j ? 1 : 0) + st * K[i][j] + ct * KK[i][j]));
  }

  // -- the executor ---------------------------------------------------------------------
  class Executor {
    constructor(device, plan, blob) {
      this.device = device; this.plan = plan; this.blob = blob;
      this.modules = {}; this.groupLayouts = {}; this.pipelineLayouts = {};
      this.textures = {}; this.geometries = {}; this.targets = {}; this.cache = {};   // cache: uniform slots and pipelines by pass
      this.frameUniform = null;
      this.view = { rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], zoom: 1, changed: false };
    }
    bytes(ref) { return this.blob.subarray(ref.offset, ref.offset + ref.length); }
    usage(names) {
      const U = GPUBufferUsage, map = { vertex: U.VERTEX, index: U.INDEX, storage: U.STORAGE, uniform: U.UNIFORM };
      return names.reduce((u, n) => u | map[n], U.COPY_DST);
    }
    bufferWith(data, usage, label) {
      const size = Math.max(4, Math.ceil(data.byteLength / 4) * 4);
      const buf = this.device.createBuffer({ label, size, usage, mappedAtCreation: true });
      new Uint8Array(buf.getMappedRange()).set(data);
      buf.unmap();
      return buf;
    }
    module(key) {
      if (!this.modules[key]) this.modules[key] = this.device.createShaderModule({ label: key, code: this.plan.shaders[key] });
      return this.modules[key];
    }
    groupLayout(name) {
      if (!this.groupLayouts[name])
        this.groupLayouts[name] = this.device.createBindGroupLayout({ label: name, entries: this.plan.bindGroupLayouts[name] });
      return this.groupLayouts[name];
    }
    pipelineLayout(key) {
      if (!this.pipelineLayouts[key])
        this.pipelineLayouts[key] = this.device.createPipelineLayout({
          bindGroupLayouts: this.plan.pipelineLayouts[key].map((g) => this.groupLayout(g)) });
      return this.pipelineLayouts[key];
    }
    target(name) {
      if (!this.targets[name]) {
        const a = this.plan.attachments[name], U = GPUTextureUsage;
        const usage = U.RENDER_ATTACHMENT | (a.samples === 1 ? U.COPY_SRC | U.TEXTURE_BINDING : 0);
        const tex = this.device.createTexture({ label: name, size: a.size, format: a.format, sampleCount: a.samples, usage });
        this.targets[name] = { texture: tex, view: tex.createView(), attachment: a };
      }
      return this.targets[name];
    }

    // one frame: every pass in plan order; resources made once are kept
    run(readback) {
      const enc = this.device.createCommandEncoder();
      const run = { enc, pass: null, writes: null, cleared: new Set(), resolved: new Set(), copies: [] };
      const renderKinds = ["draw", "clear"], queueKinds = ["make-texture", "upload-texture", "upload-mesh", "frame-uniforms"];
      const order = this.plan.passes;
      for (let i = 0; i < order.length; i++) {
        const p = order[i];
        if (!renderKinds.includes(p.kind) && !queueKinds.includes(p.kind)) this.endPass(run);
        const step = STEPS[p.kind];
        if (!step) throw new Error(`pass ${p.name} has kind ${p.kind}, which this page cannot run`);
        step.call(this, run, p, readback);
      }
      this.endPass(run);
      return run;
    }
    endPass(run) {
      if (run.pass) { run.pass.end(); run.pass = null; run.writes = null; }
    }
    renderPass(run, p) {
      const key = p.writes.join("|");
      if (run.pass && run.writes === key) return run.pass;
      this.endPass(run);
      const [color, depth] = p.writes;
      const resolve = this.plan.passes.find((q) => q.kind === "resolve" && q.reads[0] === color);
      const c = this.plan.attachments[color];
      const colorAttachment = {
        view: this.target(color).view, clearValue: c.clear,
        loadOp: run.cleared.has(color) ? "load" : "clear", storeOp: "store" };
      if (resolve) { colorAttachment.resolveTarget = this.target(resolve.writes[0]).view; run.resolved.add(resolve.name); }
      run.pass = run.enc.beginRenderPass({
        colorAttachments: [colorAttachment],
        depthStencilAttachment: {
          view: this.target(depth).view, depthClearValue: 1.0,
          depthLoadOp: run.cleared.has(depth) ? "load" : "clear", depthStoreOp: "store" } });
      run.writes = key;
      run.cleared.add(color); run.cleared.add(depth);
      return run.pass;
    }
    makeTexture(name) {
      if (this.textures[name]) return;
      const t = this.plan.textures[name], U = GPUTextureUsage;
      const tex = this.device.createTexture({
        label: t.label, size: t.size, dimension: t.dimension, format: t.format,
        mipLevelCount: t.levels.length, usage: U.TEXTURE_BINDING | U.COPY_DST });
      t.levels.forEach((level, k) => {
        const [w, h, d] = level.size;
        this.device.queue.writeTexture({ texture: tex, mipLevel: k }, this.bytes(level.data),
          { bytesPerRow: 4 * w, rowsPerImage: h }, [w, h, d]);
      });
      this.textures[name] = {
        texture: tex, dimension: t.dimension, sampler: this.device.createSampler(t.sampler),
        params: this.bufferWith(this.bytes(t.params), GPUBufferUsage.UNIFORM, "texture parameters") };
    }

    // -- uniforms, repacked from the plan's layouts ------------------------------------
    camera() {
      const cam = this.plan.camera, z = this.view.zoom;
      const ortho = cam.projection === "ortho";
      // Camera.distance of the exported camera with its zoom times z
      const d = cam.rule === "fixed" ? cam.distance / z
        : cam.rule === "ortho" ? cam.distance : Math.max(cam.fit / z, cam.radius * 1.001);
      const hh = cam.halfHeight / z;
      const V = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -d], [0, 0, 0, 1]];
      return { projection: cam.projection, distance: d, viewProj: matmul(projection(cam, d, hh), V),
               eye: ortho ? [0, 0, 1, 0] : [0, 0, d, 1], back: [0, 0, 1] };
    }
    writeFields(bytes, layout, values) {
      const f32 = new Float32Array(bytes.buffer, bytes.byteOffset, bytes.byteLength / 4);
      for (const field of this.plan.layouts[layout]) {
        if (!(field.name in values)) continue;
        f32.set(values[field.name], field.offset / 4);
      }
      return bytes;
    }
    frameBytes(p) {
      const bytes = this.bytes(p.uniform.data).slice();
      if (!this.view.changed) return bytes;
      const cam = this.camera();
      return this.writeFields(bytes, p.uniform.layout, {
        view_proj: columnMajor(cam.viewProj), eye: cam.eye, view_dir: [0, 0, -1, 0] });
    }
    objectBytes(p) {
      const bytes = this.bytes(p.uniform.data).slice();
      if (!this.view.changed) return bytes;
      const cam = this.camera(), place = p.place;
      const R = matmul(this.view.rotation, place.rotation), Rt = transpose(R), s = place.scale;
      const model = R.map((row, i) => [...row.map((v) => v * s), place.offset[i]]).concat([[0, 0, 0, 1]]);
      const normal = R.map((row) => [...row, 0]).concat([[0, 0, 0, 1]]);
      let eye;
      if (cam.projection === "perspective") {
        let e = apply3(Rt, [0, 1, 2].map((i) => (cam.eye[i] - place.offset[i]) / s));
        if (place.lightingSpace === "unit_box") e = e.map((v, i) => v * place.unitBox[3] + place.unitBox[i]);
        eye = [...e, 1];
      } else {
        eye = [...apply3(Rt, cam.back), 0];
      }
      const light = [...apply3(Rt, this.plan.light.direction), 0];
      return this.writeFields(bytes, p.uniform.layout, {
        model: columnMajor(model), normal_mat: columnMajor(normal), lit_eye: eye, lit_light: light });
    }
    uniformSlot(key, layoutName, data) {
      let slot = this.cache[key];
      if (!slot) {
        const buffer = this.device.createBuffer({ size: data.byteLength, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
        slot = this.cache[key] = { buffer, group: this.device.createBindGroup({
          layout: this.groupLayout(layoutName), entries: [{ binding: 0, resource: { buffer } }] }) };
      }
      this.device.queue.writeBuffer(slot.buffer, 0, data);
      return slot;
    }
  }

  const STEPS = {
    "make-texture"(run, p) { this.makeTexture(p.writes[0]); },
    "upload-texture"(run, p) { this.makeTexture(p.writes[0]); },
    "generate-texture"(run, p) { this.makeTexture(p.writes[0]); },
    "mip-chain"(run, p) { this.textures[p.writes[0]] = this.textures[p.reads[0]]; },
    "upload-mesh"(run, p) {
      const name = p.writes[0];
      if (this.geometries[name]) return;
      const g = this.plan.geometries[name], buffers = {};
      for (const [attr, b] of Object.entries(g.buffers))
        buffers[attr] = this.bufferWith(this.bytes(b.data), this.usage(b.usage), `${name} ${attr}`);
      this.geometries[name] = { buffers, indexCount: g.indexCount };
    },
    "compute"(run, p) {
      const name = p.writes[0];
      if (this.geometries[name]) return;
      const g = this.plan.geometries[name], c = g.compute, buffers = {};
      const pipe = this.device.createComputePipeline({
        label: c.shader, layout: "auto", compute: { module: this.module(c.shader), entryPoint: c.entryPoint } });
      const uniform = this.bufferWith(this.bytes(c.uniform), GPUBufferUsage.UNIFORM, `${name} parameters`);
      const entries = [{ binding: 0, resource: { buffer: uniform } }];
      c.outputs.forEach((o, k) => {
        buffers[o.name] = this.device.createBuffer({ label: `${name} ${o.name}`, size: o.size, usage: this.usage(o.usage) });
        entries.push({ binding: k + 1, resource: { buffer: buffers[o.name] } });
      });
      const cp = run.enc.beginComputePass({ label: p.name });
      cp.setPipeline(pipe);
      cp.setBindGroup(0, this.device.createBindGroup({ layout: pipe.getBindGroupLayout(0), entries }));
      cp.dispatchWorkgroups(...c.workgroups);
      cp.end();
      this.geometries[name] = { buffers, indexCount: g.indexCount };
    },
    "frame-uniforms"(run, p) {
      this.frameUniform = this.uniformSlot(p.name, p.uniform.layout, this.frameBytes(p));
    },
    "clear"(run, p) { this.renderPass(run, p); },
    "draw"(run, p) {
      const rp = this.renderPass(run, p);
      const slot = this.uniformSlot(p.name, p.uniform.layout, this.objectBytes(p));
      let d = this.cache[p.name + ":pipeline"];
      if (!d) {
        const desc = structuredClone(p.pipeline);
        desc.vertex.module = this.module(desc.vertex.module);
        desc.fragment.module = this.module(desc.fragment.module);
        const layoutKey = desc.layout;
        desc.layout = this.pipelineLayout(layoutKey);
        const tex = this.textures[p.texture];
        d = this.cache[p.name + ":pipeline"] = {
          pipeline: this.device.createRenderPipeline(desc),
          texGroup: this.device.createBindGroup({
            layout: this.groupLayout(this.plan.pipelineLayouts[layoutKey][1]),
            entries: [{ binding: 0, resource: { buffer: tex.params } },
                      { binding: 1, resource: tex.texture.createView() },
                      { binding: 2, resource: tex.sampler }] }) };
      }
      const geo = this.geometries[p.geometry];
      rp.setPipeline(d.pipeline);
      rp.setBindGroup(0, this.frameUniform.group);
      rp.setBindGroup(1, d.texGroup);
      rp.setBindGroup(2, slot.group);
      p.attributes.forEach((attr, loc) => {
        if (!geo.buffers[attr]) throw new Error(`${p.name}: the geometry has no ${attr}s`);
        rp.setVertexBuffer(loc, geo.buffers[attr]);
      });
      rp.setIndexBuffer(geo.buffers.index, "uint32");
      rp.drawIndexed(geo.indexCount);
    },
    "resolve"(run, p) {
      if (run.resolved.has(p.name)) return;
      const rp = run.enc.beginRenderPass({ colorAttachments: [{
        view: this.target(p.reads[0]).view, resolveTarget: this.target(p.writes[0]).view,
        loadOp: "load", storeOp: "store" }] });
      rp.end();
    },
    "readback"(run, p, readback) {
      const src = this.target(p.reads[0]);
      run.source = src;
      if (!readback) return;
      const [w, h] = src.attachment.size, row = Math.ceil((4 * w) / 256) * 256;
      const buf = this.device.createBuffer({ size: row * h, usage: GPUBufferUsage.COPY_DST | GPUBufferUsage.MAP_READ });
      run.enc.copyTextureToBuffer({ texture: src.texture }, { buffer: buf, bytesPerRow: row, rowsPerImage: h }, [w, h, 1]);
      run.copies.push({ buf, row, w, h });
    },
  };

  async function readPixels(copy) {
    await copy.buf.mapAsync(GPUMapMode.READ);
    const raw = new Uint8Array(copy.buf.getMappedRange());
    const out = new Uint8Array(copy.w * copy.h * 4);
    for (let y = 0; y < copy.h; y++) out.set(raw.subarray(y * copy.row, y * copy.row + 4 * copy.w), y * 4 * copy.w);
    copy.buf.unmap();
    copy.buf.destroy();
    return out;
  }

  // -- the page ---------------------------------------------------------------------------
  // {device, context} when a WebGPU canvas presents a frame and keeps its device; else null
  async function canvasDevice(canvas) {
    try {
      const adapter = await navigator.gpu.requestAdapter();
      if (!adapter) return null;
      const device = await adapter.requestDevice();
      let lost = false;
      device.lost.then(() => { lost = true; });
      const context = canvas.getContext("webgpu");
      if (!context) return null;
      context.configure({ device, format: "rgba8unorm", alphaMode: "opaque",
                          usage: GPUTextureUsage.RENDER_ATTACHMENT | GPUTextureUsage.COPY_DST });
      const enc = device.createCommandEncoder();
      enc.beginRenderPass({ colorAttachments: [{ view: context.getCurrentTexture().createView(),
        loadOp: "clear", storeOp: "store", clearValue: [0, 0, 0, 1] }] }).end();
      device.queue.submit([enc.finish()]);
      await device.queue.onSubmittedWorkDone();
      await new Promise((resolve) => requestAnimationFrame(() => setTimeout(resolve, 0)));
      return lost ? null : { device, context };
    } catch (err) {
      return null;
    }
  }

  async function start() {
    const plan = JSON.parse(document.getElementById("wgpu-tex-plan").textContent);
    api.plan = plan;
    if (!navigator.gpu) {
      fail("This page needs WebGPU, which this browser does not offer (see the wgpu-tex docs for browsers that do).");
      return;
    }
    let blob = decodeBase64(document.getElementById("wgpu-tex-data").textContent.trim());
    if (plan.blob && plan.blob.encoding === "deflate") {
      const inflated = new Blob([blob]).stream().pipeThrough(new DecompressionStream("deflate"));
      blob = new Uint8Array(await new Response(inflated).arrayBuffer());
    }
    if (plan.blob && blob.length !== plan.blob.bytes) throw new Error(`the page's data is damaged (${blob.length} bytes, not ${plan.blob.bytes})`);
    const [w, h] = plan.size;
    let canvas = document.getElementById("wgpu-tex-canvas");
    // a WebGPU canvas where it works (headless Chromium loses the device at the first
    // frame presented: then a fresh device renders offscreen into a 2D canvas)
    let probe = await canvasDevice(canvas);
    let device = probe && probe.device, context = probe && probe.context, fallback = null;
    if (!device) {
      const adapter = await navigator.gpu.requestAdapter();
      if (!adapter) { fail("WebGPU is present but no GPU adapter is available to this page."); return; }
      device = await adapter.requestDevice();
    }
    device.addEventListener("uncapturederror", (e) => fail(`WebGPU error: ${e.error.message}`));
    device.lost.then((info) => { if (info.reason !== "destroyed") fail(`WebGPU device lost: ${info.message}`); });
    const ex = new Executor(device, plan, blob);
    function useFallback() {   // a 2D canvas showing each frame read back
      const fresh = document.createElement("canvas");
      fresh.id = canvas.id; fresh.width = w; fresh.height = h; fresh.className = canvas.className;
      canvas.replaceWith(fresh);
      canvas = fresh;
      fallback = canvas.getContext("2d");
      context = null;
      api.display = "2d-canvas";
      attach(canvas);
    }
    async function frame(first) {
      const run = ex.run(first || !context);
      if (context) {
        device.pushErrorScope("validation");
        run.enc.copyTextureToTexture({ texture: run.source.texture }, { texture: context.getCurrentTexture() }, [w, h, 1]);
      }
      device.queue.submit([run.enc.finish()]);
      if (context) {
        const err = await device.popErrorScope();
        if (err) { useFallback(); if (!run.copies.length) redraw(); }
      }
      let pixels = null;
      if (run.copies.length) pixels = await readPixels(run.copies[0]);
      if (fallback && pixels) fallback.putImageData(new ImageData(new Uint8ClampedArray(pixels.buffer), w, h), 0, 0);
      return pixels;
    }
    let pending = false;
    function redraw() {
      if (pending) return;
      pending = true;
      requestAnimationFrame(() => { pending = false; frame(false).catch((err) => fail(err.message || err)); });
    }
    function attach(el) {
      let drag = null;
      el.addEventListener("pointerdown", (e) => {
        el.setPointerCapture(e.pointerId);
        drag = { start: ex.view.rotation, point: ballPoint(e.offsetX, e.offsetY, el.clientWidth, el.clientHeight) };
      });
      el.addEventListener("pointermove", (e) => {
        if (!drag) return;
        const p = ballPoint(e.offsetX, e.offsetY, el.clientWidth, el.clientHeight);
        ex.view.rotation = matmul(rotationBetween(drag.point, p), drag.start);
        ex.view.changed = true;
        redraw();
      });
      el.addEventListener("pointerup", () => { drag = null; });
      el.addEventListener("wheel", (e) => {
        e.preventDefault();
        ex.view.zoom = Math.min(Math.max(ex.view.zoom * Math.pow(1.1, -e.deltaY / 100), 0.05), 50);
        ex.view.changed = true;
        redraw();
      }, { passive: false });
    }
    window.addEventListener("keydown", (e) => {
      if (e.key === "r") { ex.view.rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]; ex.view.zoom = 1; ex.view.changed = false; redraw(); }
      else if (e.key === "+" || e.key === "=") { ex.view.zoom = Math.min(ex.view.zoom * 1.25, 50); ex.view.changed = true; redraw(); }
      else if (e.key === "-") { ex.view.zoom = Math.max(ex.view.zoom / 1.25, 0.05); ex.view.changed = true; redraw(); }
    });
    if (!context) useFallback(); else { api.display = "webgpu-canvas"; attach(canvas); }
    const first = await frame(true);
    api.firstFrame = () => encodeBase64(first);
    // for tests and tools: set the view (a 3x3 rotation, row-major, and a zoom), read a
    // frame back, and the uniform bytes the view repacks
    api.setView = (rotation, zoom) => { ex.view.rotation = rotation; ex.view.zoom = zoom; ex.view.changed = true; };
    api.readFrame = async () => encodeBase64(await frame(true));
    api.uniforms = () => plan.passes.filter((p) => p.uniform).map((p) => ({
      pass: p.name, bytes: encodeBase64(p.kind === "draw" ? ex.objectBytes(p) : ex.frameBytes(p)) }));
    api.ready = true;
    root.dataset.ready = "1";
  }

  start().catch((err) => fail(`wgpu-tex: ${err && err.message ? err.message : err}`));
})();
