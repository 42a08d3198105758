// The "Rendering" section and the projection choice: blend mode, shading,
// lighting, quality (the sample distance), interpolation (trilinear or true
// voxels) and orthographic/perspective.
// Holds the `render` section of the tab's state. A transfer function's
// material (a preset's or a loaded file's shading and lighting) sets the
// shading box and the lighting sliders; the user may change them after.

import { Blend, Info, Interpolation, Projection, RenderJson, TransferJson, Vec3 } from "../api/protocol";
import { Trackball } from "../camera/trackball";
import { checkbox, select } from "./dom";
import { LightingControls } from "./lighting";

export type Quality = "fast" | "normal" | "fine";
/** Sample distance as a multiple of the default (half the smallest spacing). */
const QUALITY: Record<Quality, number> = { fast: 2, normal: 1, fine: 0.5 };
const BLENDS: Blend[] = ["composite", "mip", "minip", "average"];
const QUALITIES: Quality[] = ["fast", "normal", "fine"];

export interface RenderingEvents {
  /** `render` changed (not the blend mode). */
  render(): void;
  /** The blend mode changed from `from` (`render.blend` is the new one). */
  blend(from: Blend): void;
  /** The camera's projection changed. */
  view(): void;
  /** A lighting slider moved; `interactive` while it is dragged. */
  lighting(interactive: boolean): void;
}

export class RenderingControls {
  readonly render: RenderJson;
  readonly blendSelect: HTMLSelectElement;
  readonly shadingBox: HTMLInputElement;
  readonly projectionSelect: HTMLSelectElement;
  readonly qualitySelect: HTMLSelectElement;
  readonly interpolationSelect: HTMLSelectElement;
  readonly lighting: LightingControls;
  private quality: Quality = "normal";

  constructor(
    private camera: Trackball,
    /** /api/info: the default sample distance and lighting. */
    private info: Info,
    background: Vec3,
    private on: RenderingEvents,
  ) {
    this.render = {
      blend: "composite",
      shading: true,
      interpolation: "linear",
      sample_distance: null,
      background,
      lighting: { ...info.default_lighting },
    };
    this.lighting = new LightingControls(this.render.lighting, info.max_lighting, (l, interactive) => {
      this.render.lighting = { ...l };
      this.on.lighting(interactive);
    });
    const blends: [Blend, string][] = [
      ["composite", "composite"],
      ["mip", "MIP"],
      ["minip", "MinIP"],
      ["average", "average"],
    ];
    this.blendSelect = select<Blend>("blend", blends, this.render.blend, (b) => this.setBlend(b));
    this.shadingBox = checkbox("shading", this.render.shading, (v) => this.setShading(v));
    const projections: [Projection, string][] = [
      ["orthographic", "orthographic"],
      ["perspective", "perspective"],
    ];
    this.projectionSelect = select<Projection>("projection", projections, camera.projection, (p) => this.setProjection(p));
    const qualities: [Quality, string][] = [
      ["fast", "fast (1 sample / voxel)"],
      ["normal", "normal (2 / voxel)"],
      ["fine", "fine (4 / voxel)"],
    ];
    this.qualitySelect = select<Quality>("quality", qualities, this.quality, (q) => this.setQuality(q));
    const interpolations: [Interpolation, string][] = [
      ["linear", "trilinear"],
      ["nearest", "nearest (true voxels)"],
    ];
    this.interpolationSelect = select<Interpolation>("interpolation", interpolations, this.render.interpolation, (i) =>
      this.setInterpolation(i),
    );
  }

  setInterpolation(i: Interpolation): void {
    this.render.interpolation = i;
    this.interpolationSelect.value = i;
    this.on.render();
  }

  setBlend(b: Blend): void {
    const from = this.render.blend;
    this.render.blend = b;
    this.blendSelect.value = b;
    this.on.blend(from);
  }

  nextBlend(): void {
    this.setBlend(BLENDS[(BLENDS.indexOf(this.render.blend) + 1) % BLENDS.length]);
  }

  setShading(on: boolean): void {
    this.render.shading = on;
    this.shadingBox.checked = on;
    this.on.render();
  }

  /**
   * Takes the shading and lighting `tf` asks for (core's defaults where it
   * says nothing), without sending them: the caller sends them with `tf`.
   */
  applyMaterial(tf: TransferJson): void {
    this.render.shading = tf.shading ?? true;
    this.shadingBox.checked = this.render.shading;
    this.render.lighting = { ...(tf.lighting ?? this.info.default_lighting) };
    this.lighting.value = this.render.lighting;
  }

  setProjection(p: Projection): void {
    this.camera.projection = p;
    this.projectionSelect.value = p;
    this.on.view();
  }

  toggleProjection(): void {
    this.setProjection(this.camera.projection === "orthographic" ? "perspective" : "orthographic");
  }

  setQuality(q: Quality): void {
    this.quality = q;
    this.qualitySelect.value = q;
    this.render.sample_distance = q === "normal" ? null : this.info.default_sample_distance * QUALITY[q];
    this.on.render();
  }

  nextQuality(): void {
    this.setQuality(QUALITIES[(QUALITIES.indexOf(this.quality) + 1) % QUALITIES.length]);
  }
}
