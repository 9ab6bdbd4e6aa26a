// An animated preview: the grains' x-z positions, frame by frame, on a canvas.
import { short } from "./format.js";
import { FramePlayer } from "./player.js";

const TRAILS = 5;

export class Preview {
  constructor(canvas, playButton, slider, readout) {
    this.canvas = canvas;
    this.data = null;
    this.player = new FramePlayer(playButton, slider, readout, () => this.draw());
  }

  get frame() {
    return this.player.frame;
  }

  setData(data) {
    this.player.pause();
    this.data = data;
    const xs = [];
    const zs = [0];
    for (const frame of data.position) {
      for (const p of frame) {
        xs.push(p[0]);
        zs.push(p[2]);
      }
    }
    this.x = [Math.min(...xs), Math.max(...xs)];
    this.z = [0, Math.max(...zs) * 1.1 || 1];
    if (this.x[0] === this.x[1]) this.x = [this.x[0] - 0.5, this.x[1] + 0.5];
    this.player.setTimes(data.time);
  }

  draw() {
    const c = this.canvas;
    const ctx = c.getContext("2d");
    const w = c.width;
    const h = c.height;
    const pad = { left: 50, right: 12, top: 12, bottom: 34 };
    const px = (x) => pad.left + ((x - this.x[0]) / (this.x[1] - this.x[0])) * (w - pad.left - pad.right);
    const pz = (z) => h - pad.bottom - ((z - this.z[0]) / (this.z[1] - this.z[0])) * (h - pad.top - pad.bottom);
    ctx.fillStyle = "#f4f8fb";
    ctx.fillRect(0, 0, w, h);
    // the bed
    ctx.fillStyle = "#c9b27c";
    ctx.fillRect(pad.left, pz(0), w - pad.left - pad.right, h - pad.bottom - pz(0) + 4);
    ctx.fillStyle = "#222";
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(`x from ${short(this.x[0])} to ${short(this.x[1])} m`, pad.left, h - 10);
    ctx.save();
    ctx.translate(14, h / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center";
    ctx.fillText(`z up to ${short(this.z[1])} m`, 0, 0);
    ctx.restore();
    const { position } = this.data;
    const grains = position[0]?.length || 0;
    ctx.lineWidth = 1.5;
    for (let g = 0; g < Math.min(grains, TRAILS); g++) {
      ctx.strokeStyle = "rgba(0, 114, 178, 0.45)";
      ctx.beginPath();
      for (let k = 0; k <= this.frame; k++) {
        const p = position[k][g];
        if (k === 0) ctx.moveTo(px(p[0]), pz(p[2]));
        else ctx.lineTo(px(p[0]), pz(p[2]));
      }
      ctx.stroke();
    }
    ctx.fillStyle = "#D55E00";
    for (const p of position[this.frame] || []) {
      ctx.beginPath();
      ctx.arc(px(p[0]), pz(p[2]), 5, 0, 2 * Math.PI);
      ctx.fill();
    }
  }
}
