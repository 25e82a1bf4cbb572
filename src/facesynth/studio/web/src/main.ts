// facesynth studio: the shell (tabs, project, job status). Views are created once and shown on
// demand; the design and timeline views share one WebGL renderer.
import "./style.css";
import { AnnotateView } from "./annotate";
import { getJSON, guarded, onJob, ProjectDoc } from "./api";
import { sharedRenderer } from "./blend";
import { DesignView } from "./design";
import { gallery } from "./gallery";
import { TimelineView } from "./timeline";

let project: ProjectDoc;
const current = (): ProjectDoc => project;

async function reloadProject(): Promise<void> {
  project = await getJSON<ProjectDoc>("/api/project");
  document.getElementById("project-name")!.textContent = `${project.subject} · ${Object.keys(project.expressions).length} expressions`;
}

async function main(): Promise<void> {
  await reloadProject();
  const section = (id: string) => document.getElementById(`view-${id}`)!;
  const annotate = new AnnotateView(section("annotate"), current, reloadProject);
  const design = new DesignView(section("design"), current);
  const timeline = new TimelineView(section("timeline"), current);
  const galleryView = {
    grid: document.createElement("div"),
    async show() {
      this.grid.className = "gallery-grid";
      this.grid.replaceChildren(...gallery(project));
      if (!section("gallery").contains(this.grid)) section("gallery").append(this.grid);
    },
  };
  const views: Record<string, { show(): Promise<void>; hide?(): void }> = { annotate, gallery: galleryView, design, timeline };
  let active = "";
  const activate = async (name: string) => {
    if (!views[name]) name = "annotate";
    if (active && active !== name) views[active].hide?.();
    active = name;
    document.querySelectorAll<HTMLElement>(".view").forEach((v) => v.classList.toggle("active", v.id === `view-${name}`));
    document.querySelectorAll<HTMLButtonElement>("nav#tabs button").forEach((b) => b.classList.toggle("active", b.dataset.tab === name));
    if (location.hash !== `#${name}`) history.replaceState(null, "", `#${name}`);
    await guarded(() => views[name].show());
    document.body.dataset.ready = name;
  };
  document.querySelectorAll<HTMLButtonElement>("nav#tabs button").forEach((b) => (b.onclick = () => activate(b.dataset.tab!)));
  window.addEventListener("hashchange", () => activate(location.hash.slice(1)));
  const status = document.getElementById("job-status")!;
  onJob((busy, line) => (status.textContent = busy ? `working… ${line ?? ""}`.slice(0, 90) : `last job: ${line}`));
  // Handles for the browser tests and for the curious (the console).
  Object.assign(window, { studio: { annotate, design, timeline, renderer: sharedRenderer(), reloadProject } });
  await activate(location.hash.slice(1) || "annotate");
}

void main();
