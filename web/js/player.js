// Play, pause and a time slider over a run's frames: the x-z preview and the 3D view share it.
import { short } from "./format.js";

const LOOP_SECONDS = 6;

export class FramePlayer {
  // onShow(k) draws frame k; the slider's label and the readout say the time; `words` are the
  // button's two names, told apart from another player's on the page.
  constructor(playButton, slider, readout, onShow, words = { play: "Play", pause: "Pause" }) {
    this.words = words;
    this.playButton = playButton;
    this.slider = slider;
    this.readout = readout;
    this.onShow = onShow;
    this.time = [];
    this.frame = 0;
    this.playing = false;
    playButton.addEventListener("click", () => (this.playing ? this.pause() : this.play()));
    slider.addEventListener("input", () => {
      this.pause();
      this.show(Number(slider.value));
    });
  }

  setTimes(time) {
    this.pause();
    this.time = time;
    this.slider.max = String(Math.max(0, time.length - 1));
    this.show(0);
  }

  play() {
    const n = this.time.length;
    if (n < 2) return;
    if (this.frame >= n - 1) this.frame = 0;
    this.playing = true;
    this.playButton.textContent = this.words.pause;
    this.playButton.setAttribute("aria-pressed", "true");
    const perFrame = (LOOP_SECONDS * 1000) / n;
    let last = performance.now();
    let carry = 0;
    const tick = (now) => {
      if (!this.playing) return;
      carry += now - last;
      last = now;
      const steps = Math.floor(carry / perFrame);
      if (steps > 0) {
        carry -= steps * perFrame;
        const next = this.frame + steps;
        if (next >= n - 1) {
          this.show(n - 1);
          this.pause();
          return;
        }
        this.show(next);
      }
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }

  pause() {
    this.playing = false;
    this.playButton.textContent = this.words.play;
    this.playButton.setAttribute("aria-pressed", "false");
  }

  show(k) {
    if (!this.time.length) return;
    this.frame = k;
    this.slider.value = String(k);
    const text = `t = ${short(this.time[k])} s (frame ${k + 1} of ${this.time.length})`;
    this.slider.setAttribute("aria-valuetext", text);
    this.readout.textContent = text;
    this.onShow(k);
  }
}
