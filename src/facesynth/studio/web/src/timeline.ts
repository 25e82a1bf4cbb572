// Timeline (§5, "keyframe animation"): blend, pose and gaze tracks of keyframes with editable
// Bézier timing, scrubbing and playback on the real-time view, an audio track with its waveform
// for synchronisation, and exports (video, GLB) run on the server.
import { ApiError, el, followJob, getJSON, guarded, ProjectDoc, sendJSON } from "./api";
import { sharedRenderer } from "./blend";
import { dropTarget, gallery } from "./gallery";

type Track = "blend" | "pose" | "gaze";
interface Key {
  time: number;
  value: unknown;
  easing?: [number, number, number, number];
}
interface TimelineDoc {
  format: string;
  duration: number;
  fps: number;
  tracks: Partial<Record<Track, Key[]>> & { rig?: Key[] };
}
interface Samples {
  fps: number;
  names: string[];
  times: number[];
  weights: number[][];
  rotation_deg: number[][];
  translation: number[][];
  gaze_deg: number[][];
  /** A take's (facesynth track -o timeline.json): the rig's 52 ARKit weights per frame. */
  rig?: number[][];
}

const TRACKS: Track[] = ["blend", "pose", "gaze"];
const HEADER = 80;
const RULER = 22;
const ROW = 46;
const PRESETS: Record<string, [number, number, number, number]> = {
  linear: [0, 0, 1, 1],
  ease: [0.25, 0.1, 0.25, 1],
  "ease-in-out": [0.42, 0, 0.58, 1],
  overshoot: [0.3, 0, 0.4, 1.4],
};

export class TimelineView {
  readonly renderer = sharedRenderer();
  doc: TimelineDoc = { format: "facesynth/timeline@1", duration: 5, fps: 24, tracks: {} };
  time = 0;
  playing = false;
  private samples: Samples | null = null;
  private sampling: Promise<Samples | null> | null = null;
  private selected: { track: Track; index: number } | null = null;
  private strip = el("div", { class: "strip" });
  private gl = el("div", { class: "gl", id: "timeline-gl" });
  private hud = el("div", { class: "hud" });
  private tracksBox = el("div", { class: "tracks", id: "tracks" });
  private canvas = el("canvas");
  private editor = el("div", {});
  private timeLabel = el("span", { id: "time-label" }, "0.00 s");
  private playButton = el("button", { id: "play" }, "Play");
  private exportsBox = el("div", { class: "row", id: "exports" });
  private audio: { buffer: AudioBuffer; peaks: Float32Array; ctx: AudioContext; source: AudioBufferSourceNode | null } | null = null;
  private clock = { start: 0, from: 0 };
  private drag: { kind: "scrub" | "key"; track?: Track; index?: number; moved: boolean } | null = null;
  playedFrames = 0;
  private drawnAt = 0;

  constructor(
    readonly root: HTMLElement,
    private project: () => ProjectDoc,
  ) {
    const transport = el("div", { class: "transport" });
    this.playButton.onclick = () => (this.playing ? this.pause() : this.play());
    const rewind = el("button", { id: "rewind" }, "Start");
    rewind.onclick = () => this.seek(0);
    const duration = el("input", { type: "number", min: "0.5", max: "600", step: "0.5", value: String(this.doc.duration), id: "duration", style: "width:70px" });
    duration.onchange = () => {
      const d = Number(duration.value);
      if (d > 0) {
        this.doc.duration = Math.max(d, ...this.allKeys().map((k) => k.time));
        void this.save();
      }
    };
    const audioInput = el("input", { type: "file", accept: "audio/*", id: "audio-file" });
    audioInput.onchange = () => audioInput.files?.[0] && this.loadAudio(audioInput.files[0]);
    transport.append(rewind, this.playButton, this.timeLabel, el("span", { class: "dim" }, "duration (s)"), duration, el("span", { class: "dim" }, "audio"), audioInput);
    this.tracksBox.append(this.canvas);
    this.gl.append(this.hud);
    const exportVideo = el("button", { id: "export-video" }, "Export video");
    exportVideo.onclick = () => this.export("video");
    const exportGlb = el("button", { id: "export-glb" }, "Export GLB");
    exportGlb.onclick = () => this.export("glb");
    const undo = el("button", {}, "Undo");
    undo.onclick = () => this.step("undo");
    const redo = el("button", {}, "Redo");
    redo.onclick = () => this.step("redo");
    root.append(
      el("div", { class: "centre" }, this.strip, this.gl, transport, this.tracksBox),
      el(
        "div",
        { class: "side right" },
        el("h3", {}, "Keyframe"),
        this.editor,
        el("h3", {}, "History"),
        el("div", { class: "row" }, undo, redo),
        el("h3", {}, "Export"),
        el("div", { class: "row" }, exportVideo, exportGlb),
        this.exportsBox,
        el("p", { class: "dim" }, "Double-click a track to add a keyframe; drag keyframes in time; drag an expression from the strip onto the blend track. Click or drag the ruler to scrub."),
      ),
    );
    dropTarget(this.tracksBox, (name, e) => this.dropped(name, e));
    this.canvas.addEventListener("pointerdown", (e) => this.down(e));
    this.canvas.addEventListener("pointermove", (e) => this.move(e));
    this.canvas.addEventListener("pointerup", () => this.up());
    this.canvas.addEventListener("dblclick", (e) => this.addAt(e));
    new ResizeObserver(() => this.draw()).observe(this.tracksBox);
    this.renderEditor();
  }

  async show(): Promise<void> {
    this.strip.replaceChildren(...gallery(this.project(), true));
    this.renderer.mount(this.gl);
    try {
      this.doc = await getJSON<TimelineDoc>("/api/timeline");
    } catch (err) {
      if (!(err instanceof ApiError && err.status === 404)) throw err;
    }
    this.doc.tracks ??= {};
    (document.getElementById("duration") as HTMLInputElement).value = String(this.doc.duration);
    this.samples = null;
    this.renderer.setRigWeights(null); // whatever another view posed: the timeline's own frames
    this.draw();
    this.renderEditor();
    if (!this.project().subject_ready) return;
    await this.renderer.load();
    this.renderer.onBeforeFrame = (now) => this.tick(now);
    this.renderer.start();
    await this.seek(this.time);
  }

  hide(): void {
    this.pause();
    this.renderer.onBeforeFrame = null;
    this.renderer.setRigWeights(null);
  }

  private allKeys(): Key[] {
    return [...TRACKS.flatMap((t) => this.doc.tracks[t] ?? []), ...(this.doc.tracks.rig ?? [])];
  }

  private async save(): Promise<void> {
    for (const t of TRACKS) this.doc.tracks[t]?.sort((a, b) => a.time - b.time);
    for (const t of TRACKS) if (this.doc.tracks[t]?.length === 0) delete this.doc.tracks[t];
    this.samples = null;
    this.draw();
    this.renderEditor();
    const ok = await guarded(() => sendJSON("PUT", "/api/timeline", this.doc));
    if (!ok) {
      // Refused (the server names the field): show what is saved.
      this.doc = await getJSON<TimelineDoc>("/api/timeline").catch(() => this.doc);
      this.draw();
    }
    await this.seek(this.time);
  }

  private async step(which: string): Promise<void> {
    await guarded(() => sendJSON("POST", `/api/timeline/${which}`));
    this.doc = await getJSON<TimelineDoc>("/api/timeline").catch(() => ({ format: "facesynth/timeline@1", duration: 5, fps: 24, tracks: {} }));
    this.selected = null;
    this.samples = null;
    this.draw();
    this.renderEditor();
    await this.seek(this.time);
  }

  /** The timeline sampled by the server (weights, pose, gaze per frame), fetched once per edit. */
  private async sampled(): Promise<Samples | null> {
    if (this.samples) return this.samples;
    if (!this.allKeys().length) return null;
    this.sampling ??= guarded(() => sendJSON<Samples>("POST", "/api/timeline/sample", { timeline: this.doc, fps: 30 })).then(async (s) => {
      // A take plays on the person's rig: its shapes come once, the browser poses it per frame.
      if (s?.rig && !(await this.renderer.loadRig())) {
        this.hud.textContent = "this take needs the project's current rig (run facesynth rig)";
        s = undefined;
      }
      this.sampling = null;
      this.samples = s ?? null;
      return this.samples;
    });
    return this.sampling;
  }

  private showFrame(s: Samples, t: number): void {
    const i = Math.max(0, Math.min(s.times.length - 1, Math.round(t * s.fps)));
    this.renderer.setGlobal(s.weights[i]);
    this.renderer.setRigWeights(s.rig ? s.rig[i] : null);
    this.renderer.setPose(s.rotation_deg[i], s.translation[i]);
    this.renderer.setGaze(s.gaze_deg[i][0], s.gaze_deg[i][1]);
  }

  async seek(t: number): Promise<void> {
    this.time = Math.max(0, Math.min(this.doc.duration, t));
    this.timeLabel.textContent = `${this.time.toFixed(2)} s`;
    this.draw();
    const s = await this.sampled();
    if (s && this.renderer.geometry) this.showFrame(s, this.time);
  }

  async play(): Promise<void> {
    const s = await this.sampled();
    if (!s || !this.renderer.geometry) return;
    if (this.time >= this.doc.duration - 1e-6) this.time = 0;
    this.playing = true;
    this.playButton.textContent = "Pause";
    this.clock = { start: performance.now(), from: this.time };
    if (this.audio) {
      const { ctx, buffer } = this.audio;
      await ctx.resume();
      const source = ctx.createBufferSource();
      source.buffer = buffer;
      source.connect(ctx.destination);
      if (this.time < buffer.duration) source.start(0, this.time);
      this.audio.source = source;
      this.clock = { start: ctx.currentTime * 1000, from: this.time };
    }
  }

  pause(): void {
    this.playing = false;
    this.playButton.textContent = "Play";
    this.audio?.source?.stop();
    if (this.audio) this.audio.source = null;
  }

  private now(): number {
    return this.audio ? this.audio.ctx.currentTime * 1000 : performance.now();
  }

  /** Called before each frame: playback follows the clock (the audio's when there is audio). */
  private tick(now: number): void {
    if (!this.playing || !this.samples) return;
    const t = this.clock.from + (this.now() - this.clock.start) / 1000;
    if (t >= this.doc.duration) {
      this.time = this.doc.duration;
      this.pause();
    } else this.time = t;
    this.showFrame(this.samples, this.time);
    this.playedFrames++;
    // The playhead and the labels a few times a second (text and 2D canvases are costly to
    // re-raster every frame in software compositing); the 3D view every frame.
    if (now - this.drawnAt < 100 && this.playing) return;
    this.drawnAt = now;
    this.timeLabel.textContent = `${this.time.toFixed(2)} s`;
    this.draw();
    const f = this.renderer.frames.filter((x) => now - x.t < 1000);
    const work = f.length ? f.reduce((a, x) => a + x.work, 0) / f.length : 0;
    this.hud.textContent = `${f.length} frames/s · ${work.toFixed(1)} ms/frame`;
  }

  private async loadAudio(file: File): Promise<void> {
    const ctx = new AudioContext();
    const buffer = await ctx.decodeAudioData(await file.arrayBuffer());
    const data = buffer.getChannelData(0);
    const n = 2000;
    const peaks = new Float32Array(n);
    const per = Math.max(1, Math.floor(data.length / n));
    for (let i = 0; i < n; i++) {
      let m = 0;
      for (let j = i * per; j < Math.min(data.length, (i + 1) * per); j++) m = Math.max(m, Math.abs(data[j]));
      peaks[i] = m;
    }
    this.audio = { buffer, peaks, ctx, source: null };
    if (buffer.duration > this.doc.duration) {
      this.doc.duration = Math.ceil(buffer.duration * 2) / 2;
      (document.getElementById("duration") as HTMLInputElement).value = String(this.doc.duration);
      void this.save();
    }
    this.draw();
  }

  private x(t: number): number {
    return HEADER + (t / this.doc.duration) * (this.canvas.width - HEADER - 10);
  }

  private t(x: number): number {
    return Math.max(0, Math.min(this.doc.duration, ((x - HEADER) / (this.canvas.width - HEADER - 10)) * this.doc.duration));
  }

  draw(): void {
    const c = this.canvas;
    const r = this.tracksBox.getBoundingClientRect();
    if (r.width && (c.width !== Math.round(r.width) || c.height !== Math.round(r.height))) {
      c.width = Math.round(r.width);
      c.height = Math.round(r.height);
    }
    const ctx = c.getContext("2d");
    if (!ctx) return;
    ctx.fillStyle = "#17191d";
    ctx.fillRect(0, 0, c.width, c.height);
    ctx.font = "11px system-ui";
    // Ruler
    ctx.fillStyle = "#23262b";
    ctx.fillRect(0, 0, c.width, RULER);
    ctx.fillStyle = "#9aa0aa";
    const step = this.doc.duration > 30 ? 5 : this.doc.duration > 10 ? 1 : 0.5;
    for (let s = 0; s <= this.doc.duration + 1e-9; s += step) {
      const x = this.x(s);
      ctx.fillRect(x, RULER - 6, 1, 6);
      if (Math.abs(s - Math.round(s)) < 1e-9) ctx.fillText(`${s}s`, x + 2, 12);
    }
    const take = this.doc.tracks.rig ?? [];
    const rows: string[] = [take.length ? "rig (take)" : "blend", "pose", "gaze", "audio"];
    rows.forEach((name, i) => {
      const y = RULER + i * ROW;
      ctx.fillStyle = i % 2 ? "#1b1e22" : "#1f2227";
      ctx.fillRect(0, y, c.width, ROW);
      ctx.fillStyle = "#e4e6ea";
      ctx.fillText(name, 8, y + ROW / 2 + 4);
    });
    // Audio waveform
    if (this.audio) {
      const y0 = RULER + 3 * ROW + ROW / 2;
      ctx.strokeStyle = "#6fcf97";
      ctx.beginPath();
      const { peaks, buffer } = this.audio;
      for (let x = HEADER; x < c.width - 10; x++) {
        const t = this.t(x);
        if (t > buffer.duration) break;
        const p = peaks[Math.min(peaks.length - 1, Math.floor((t / buffer.duration) * peaks.length))];
        ctx.moveTo(x, y0 - p * (ROW / 2 - 3));
        ctx.lineTo(x, y0 + p * (ROW / 2 - 3));
      }
      ctx.stroke();
    }
    // A take's rig keys (one a sample): ticks on the first row, played, not edited here.
    if (take.length) {
      ctx.fillStyle = "#4fa3ff";
      for (const k of take) ctx.fillRect(this.x(k.time), RULER + ROW / 2 - 6, 1, 12);
    }
    // Keyframes, with the segments between them
    TRACKS.forEach((track, i) => {
      const keys = this.doc.tracks[track] ?? [];
      const y = RULER + i * ROW + ROW / 2;
      ctx.strokeStyle = "#4a5060";
      ctx.beginPath();
      keys.forEach((k, j) => (j ? ctx.lineTo(this.x(k.time), y) : ctx.moveTo(this.x(k.time), y)));
      ctx.stroke();
      keys.forEach((k, j) => {
        const sel = this.selected?.track === track && this.selected.index === j;
        const x = this.x(k.time);
        ctx.fillStyle = sel ? "#ffffff" : track === "blend" ? "#4fa3ff" : track === "pose" ? "#ffb74d" : "#ba68c8";
        ctx.beginPath();
        ctx.moveTo(x, y - 7);
        ctx.lineTo(x + 7, y);
        ctx.lineTo(x, y + 7);
        ctx.lineTo(x - 7, y);
        ctx.closePath();
        ctx.fill();
        if (track === "blend" && k.value && typeof k.value === "object") {
          const main = Object.entries(k.value as Record<string, number>).sort((a, b) => b[1] - a[1])[0];
          ctx.fillStyle = "#9aa0aa";
          ctx.fillText(main ? main[0] : "neutral", x + 9, y - 8);
        }
      });
    });
    ctx.fillStyle = "#ff5252";
    ctx.fillRect(this.x(this.time) - 1, 0, 2, c.height);
  }

  private hit(e: PointerEvent | MouseEvent): { track: Track; index: number } | null {
    const r = this.canvas.getBoundingClientRect();
    const px = e.clientX - r.left;
    const py = e.clientY - r.top;
    const row = Math.floor((py - RULER) / ROW);
    const track = TRACKS[row];
    if (!track) return null;
    const keys = this.doc.tracks[track] ?? [];
    const index = keys.findIndex((k) => Math.abs(this.x(k.time) - px) < 8);
    return index >= 0 ? { track, index } : null;
  }

  private down(e: PointerEvent): void {
    const r = this.canvas.getBoundingClientRect();
    const py = e.clientY - r.top;
    this.canvas.setPointerCapture(e.pointerId);
    const key = this.hit(e);
    if (key) {
      this.selected = key;
      this.drag = { kind: "key", ...key, moved: false };
      this.renderEditor();
      this.draw();
    } else if (py < RULER || py > RULER + 3 * ROW) {
      this.drag = { kind: "scrub", moved: false };
      void this.seek(this.t(e.clientX - r.left));
    }
  }

  private move(e: PointerEvent): void {
    if (!this.drag) return;
    const r = this.canvas.getBoundingClientRect();
    const t = this.t(e.clientX - r.left);
    this.drag.moved = true;
    if (this.drag.kind === "scrub") void this.seek(t);
    else {
      const key = this.doc.tracks[this.drag.track!]![this.drag.index!];
      key.time = Math.round(t * 100) / 100;
      this.draw();
    }
  }

  private up(): void {
    const drag = this.drag;
    this.drag = null;
    if (drag?.kind === "key" && drag.moved) {
      const key = this.doc.tracks[drag.track!]![drag.index!];
      void this.save().then(() => {
        const i = this.doc.tracks[drag.track!]?.indexOf(key) ?? -1;
        this.selected = i >= 0 ? { track: drag.track!, index: i } : null;
        this.renderEditor();
        this.draw();
      });
    }
  }

  private defaultValue(track: Track): unknown {
    if (track === "blend") return {};
    if (track === "pose") return { rotation_deg: [0, 0, 0], translation: [0, 0, 0] };
    return [0, 0];
  }

  /** Adds a keyframe (a key at the same time on the track is replaced). */
  addKey(track: Track, time: number, value: unknown): void {
    if (track === "blend" && this.doc.tracks.rig?.length) {
      // A take plays the rig; a timeline blends expressions or plays the rig, not both.
      this.hud.textContent = "this timeline is a take (the rig's): its blend is not edited here";
      return;
    }
    const keys = (this.doc.tracks[track] ??= []);
    const t = Math.round(time * 100) / 100;
    const same = keys.findIndex((k) => Math.abs(k.time - t) < 1e-6);
    const key: Key = { time: t, value, easing: [...PRESETS["ease-in-out"]] };
    if (same >= 0) keys[same] = key;
    else keys.push(key);
    void this.save().then(() => {
      this.selected = { track, index: this.doc.tracks[track]!.indexOf(key) };
      this.renderEditor();
      this.draw();
    });
  }

  private addAt(e: MouseEvent): void {
    const r = this.canvas.getBoundingClientRect();
    const track = TRACKS[Math.floor((e.clientY - r.top - RULER) / ROW)];
    if (!track || this.hit(e)) return;
    this.addKey(track, this.t(e.clientX - r.left), this.defaultValue(track));
  }

  private dropped(name: string, e: DragEvent): void {
    const r = this.canvas.getBoundingClientRect();
    const neutral = this.project().neutral;
    this.addKey("blend", this.t(e.clientX - r.left), name === neutral ? {} : { [name]: 1 });
  }

  private renderEditor(): void {
    const sel = this.selected;
    const key = sel ? this.doc.tracks[sel.track]?.[sel.index] : undefined;
    if (!sel || !key) {
      this.editor.replaceChildren(el("p", { class: "dim" }, "No keyframe selected."));
      return;
    }
    const parts: HTMLElement[] = [];
    const time = el("input", { type: "number", step: "0.05", min: "0", value: String(key.time), id: "key-time", style: "width:80px" });
    time.onchange = () => {
      key.time = Math.max(0, Math.min(this.doc.duration, Number(time.value)));
      void this.save();
    };
    parts.push(el("div", { class: "row" }, `${sel.track} key at`, time, "s"));
    const number = (label: string, value: number, set: (v: number) => void, min = -1, max = 1.5, stepv = 0.01) => {
      const out = el("span", {}, value.toFixed(2));
      const input = el("input", { type: "range", min: String(min), max: String(max), step: String(stepv), value: String(value) });
      input.oninput = () => {
        set(Number(input.value));
        out.textContent = Number(input.value).toFixed(2);
      };
      input.onchange = () => void this.save();
      return el("label", { class: "slider" }, el("span", {}, label), input, out);
    };
    if (sel.track === "blend") {
      const v = key.value as Record<string, number>;
      const names = Object.keys(this.project().expressions).filter((n) => n !== this.project().neutral);
      for (const n of names) parts.push(number(n, v[n] ?? 0, (x) => (x === 0 ? delete v[n] : (v[n] = x)), -0.5, 1.5));
    } else if (sel.track === "pose") {
      const v = key.value as { rotation_deg: number[]; translation: number[] };
      ["yaw", "pitch", "roll"].forEach((l, i) => parts.push(number(`${l} (deg)`, v.rotation_deg[i], (x) => (v.rotation_deg[i] = x), -60, 60, 1)));
      ["x", "y", "z"].forEach((l, i) => parts.push(number(`${l} (cm)`, v.translation[i], (x) => (v.translation[i] = x), -20, 20, 0.5)));
    } else {
      const v = key.value as number[];
      ["yaw", "pitch"].forEach((l, i) => parts.push(number(`gaze ${l}`, v[i], (x) => (v[i] = x), -30, 30, 1)));
    }
    parts.push(el("h3", {}, "Timing into this key"), this.bezierEditor(key));
    const del = el("button", { id: "delete-key" }, "Delete keyframe");
    del.onclick = () => {
      this.doc.tracks[sel.track]!.splice(sel.index, 1);
      this.selected = null;
      void this.save();
    };
    parts.push(del);
    this.editor.replaceChildren(...parts);
  }

  /** Cubic Bézier timing of the segment ending at ``key``: drag the two control points. */
  private bezierEditor(key: Key): HTMLElement {
    key.easing ??= [0, 0, 1, 1];
    const e = key.easing;
    const c = el("canvas", { class: "bezier", width: "160", height: "160", id: "bezier" });
    const M = 20;
    const S = 120;
    const toPx = (x: number, y: number): [number, number] => [M + x * S, 160 - M - y * S];
    const fromPx = (px: number, py: number): [number, number] => [Math.max(0, Math.min(1, (px - M) / S)), Math.max(-0.5, Math.min(1.5, (160 - M - py) / S))];
    const draw = () => {
      const ctx = c.getContext("2d")!;
      ctx.fillStyle = "#111";
      ctx.fillRect(0, 0, 160, 160);
      ctx.strokeStyle = "#333";
      ctx.strokeRect(M, M, S, S);
      const p0 = toPx(0, 0);
      const p1 = toPx(e[0], e[1]);
      const p2 = toPx(e[2], e[3]);
      const p3 = toPx(1, 1);
      ctx.strokeStyle = "#666";
      ctx.beginPath();
      ctx.moveTo(...p0);
      ctx.lineTo(...p1);
      ctx.moveTo(...p3);
      ctx.lineTo(...p2);
      ctx.stroke();
      ctx.strokeStyle = "#4fa3ff";
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(...p0);
      ctx.bezierCurveTo(...p1, ...p2, ...p3);
      ctx.stroke();
      ctx.lineWidth = 1;
      ctx.fillStyle = "#ffd54f";
      for (const p of [p1, p2]) {
        ctx.beginPath();
        ctx.arc(p[0], p[1], 5, 0, 2 * Math.PI);
        ctx.fill();
      }
    };
    let dragging = -1;
    c.addEventListener("pointerdown", (ev) => {
      const r = c.getBoundingClientRect();
      const px = ev.clientX - r.left;
      const py = ev.clientY - r.top;
      const d1 = Math.hypot(...sub(toPx(e[0], e[1]), [px, py]));
      const d2 = Math.hypot(...sub(toPx(e[2], e[3]), [px, py]));
      dragging = d1 < d2 ? 0 : 2;
      c.setPointerCapture(ev.pointerId);
    });
    c.addEventListener("pointermove", (ev) => {
      if (dragging < 0) return;
      const r = c.getBoundingClientRect();
      const [x, y] = fromPx(ev.clientX - r.left, ev.clientY - r.top);
      e[dragging] = Math.round(x * 100) / 100;
      e[dragging + 1] = Math.round(y * 100) / 100;
      draw();
    });
    c.addEventListener("pointerup", () => {
      if (dragging >= 0) void this.save();
      dragging = -1;
    });
    draw();
    const presets = Object.entries(PRESETS).map(([name, p]) => {
      const b = el("button", {}, name);
      b.onclick = () => {
        e.splice(0, 4, ...p);
        void this.save();
      };
      return b;
    });
    return el("div", {}, c, el("div", { class: "row" }, ...presets));
  }

  private async export(kind: "video" | "glb"): Promise<void> {
    const started = await guarded(() => sendJSON<{ job: string }>("POST", "/api/export", { kind, size: 512 }));
    if (!started) return;
    const status = el("span", { class: "dim" }, `exporting ${kind}…`);
    this.exportsBox.replaceChildren(status);
    const state = await followJob(started.job, (line) => (status.textContent = line));
    if (state.status === "done") {
      const file = String(state.result.file);
      this.exportsBox.replaceChildren(el("a", { href: String(state.result.url), download: file, id: `download-${kind}` }, `Download ${file}`));
    } else status.textContent = `export failed: ${state.lines[state.lines.length - 1] ?? ""}`;
  }
}

const sub = (a: [number, number], b: [number, number]): [number, number] => [a[0] - b[0], a[1] - b[1]];
