// The robot's face: draws eyes, brows and mouth, and follows what the server sends over
// /ws (plugins/actuator/web_face/README.md, "Protocol"). Every frame eases the drawn face
// towards a target made of the emotion, the current viseme, the blink and the gaze.
"use strict";

(function () {
  // Each face as numbers the drawing eases towards. brow: raise (px, up is negative) and
  // tilt (degrees, positive raises the inner ends); eye: how open (1 = round); smile: how far
  // the corners rise (px); width of the mouth (px); rest: how open the mouth is at rest;
  // look: a bias of the gaze; brow_skew: one brow up, the other down (thinking).
  const FACES = {
    neutral: { brow: 0, tilt: 0, eye: 1.0, smile: 4, width: 86, rest: 0, look: [0, 0], brow_skew: 0, head: 0 },
    happy: { brow: -10, tilt: 3, eye: 0.78, smile: 24, width: 112, rest: 4, look: [0, 0], brow_skew: 0, head: 0 },
    sad: { brow: 6, tilt: 16, eye: 0.72, smile: -16, width: 76, rest: 0, look: [0, -0.45], brow_skew: 0, head: 0 },
    surprised: { brow: -24, tilt: 0, eye: 1.22, smile: 0, width: 54, rest: 22, look: [0, 0], brow_skew: 0, head: 0 },
    thinking: { brow: -4, tilt: -8, eye: 0.9, smile: -3, width: 58, rest: 0, look: [0.55, 0.6], brow_skew: 10, head: -4 },
    listening: { brow: -10, tilt: 4, eye: 1.1, smile: 9, width: 78, rest: 0, look: [0, 0], brow_skew: 0, head: 5 },
  };
  // The 15 visemes of the MPEG-4 / Oculus set (actuator.tts_flite) as how open (0..1), how
  // wide (stretched lips) and how round (pursed) the mouth is.
  const VISEMES = {
    sil: [0, 0, 0], PP: [0, 0, 0.1], FF: [0.12, 0.1, 0], TH: [0.22, 0.05, 0], DD: [0.32, 0.1, 0],
    kk: [0.4, 0.05, 0], CH: [0.3, 0, 0.45], SS: [0.16, 0.35, 0], nn: [0.24, 0.1, 0], RR: [0.3, 0, 0.5],
    aa: [1.0, 0.1, 0], E: [0.6, 0.35, 0], ih: [0.42, 0.3, 0], oh: [0.72, 0, 0.6], ou: [0.45, 0, 0.85],
  };
  const MOUTH = { x: 200, y: 228, open_px: 30 };

  const el = (id) => document.getElementById(id);
  const right_eye = el("eye-left").cloneNode(true);
  right_eye.id = "eye-right";
  right_eye.setAttribute("transform", "translate(270 125)");
  el("eye-left").after(right_eye);
  const mouth = el("mouth");
  const caption = el("caption");
  const root = document.documentElement;

  // What the server said last, and what the page shows.
  const face = {
    emotion: "neutral",
    from: "",
    line: null,
    config: { idle_motion: true, caption: true },
    speeches: {},  // speech id -> [[viseme, start_s, end_s], ...]
    playing: null,  // {speech, t0 (performance.now() at its start), utterance_wall_ms, moved}
    gaze: null,     // {x, y} from the server, or null: idle wandering
    viseme: "sil",
    connected: false,
    connects: 0,
    lines: 0,
    metrics: [],    // per speech: when its mouth first moved (bench, tests)
    history: [],    // the lines shown, in order (tests)
    settled: false, // the drawing has reached its target and the mouth is closed
  };
  const drawn = { brow: 0, tilt: 0, eye: 1, smile: 4, width: 86, rest: 0, open: 0, wide: 0, round: 0,
                  gx: 0, gy: 0, brow_skew: 0, head: 0 };
  let snap = false, state_seen = false, connect_failed = false;
  let blink_until = 0, next_blink = performance.now() + 2500;
  let wander = [0, 0], next_wander = performance.now() + 1500;

  function set_emotion(name, from) {
    face.emotion = FACES[name] ? name : "neutral";
    face.from = from || "";
    face.settled = false;  // until a frame has drawn towards the new face
    root.dataset.emotion = face.emotion;
  }

  function show_line(line) {
    face.line = line;
    if (!line) return;
    // Each line once, also when a reconnection's state repeats the last one.
    if (!face.history.length || face.history[face.history.length - 1].n !== line.n) {
      face.history.push({ n: line.n, text: line.text, emotion: line.emotion, from: line.from, kind: line.kind || "",
                          utterance_wall_ms: line.utterance_wall_ms,
                          shown_wall_ms: performance.timeOrigin + performance.now() });
      if (face.history.length > 500) face.history.shift();
    }
    set_emotion(line.emotion, line.from);
    const show = !!line.caption && !!line.text;
    caption.hidden = !show;
    caption.textContent = show ? line.text : "";
  }

  function play(speech, elapsed_s, utterance_wall_ms) {
    face.playing = { speech, t0: performance.now() - 1000 * (elapsed_s || 0), utterance_wall_ms, moved: false };
  }

  function apply_state(s) {
    state_seen = true;
    snap = true;  // a page that (re)connects shows the face at once, not easing into it
    face.config = Object.assign({ idle_motion: true, caption: true }, s.config || {});
    face.speeches = s.speeches || {};
    face.gaze = s.gaze || null;
    face.playing = null;
    if (s.line) {
      face.lines = s.line.n || face.lines;
      show_line(s.line);
    }
    if (s.playing) play(s.playing.speech, s.playing.elapsed_s, 0);
  }

  function on_message(m) {
    face.settled = false;  // whatever it changes, the next frame says whether the drawing is at rest
    switch (m.type) {
      case "state": apply_state(m); break;
      case "line": face.lines = m.n; show_line(m); break;
      case "visemes": (face.speeches[m.speech] = face.speeches[m.speech] || []).push(...m.visemes); break;
      case "play": play(m.speech, m.elapsed_s, m.utterance_wall_ms); break;
      case "end":
        if (face.playing && face.playing.speech === m.speech) face.playing = null;
        delete face.speeches[m.speech];
        break;
      case "gaze": face.gaze = { x: m.x, y: m.y }; break;
    }
  }

  // The viseme under the playing speech's clock, and when it began (s); sil before, between
  // and after.
  function current_viseme(now) {
    const p = face.playing;
    const list = p && face.speeches[p.speech];
    if (!list) return ["sil", 0];
    const t = (now - p.t0) / 1000;
    for (const [v, start, end] of list) if (t >= start && t < end) return [v, start];
    return ["sil", 0];
  }

  // Reconnects with a growing, jittered delay (0.25 s doubling to 5 s), so that a restarted
  // robot is found again within seconds and a robot that stays away is not hammered.
  let backoff_ms = 250;
  function connect() {
    const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
    ws.onopen = () => {
      backoff_ms = 250;
      face.connected = true;
      face.connects += 1;
      root.dataset.connected = "true";
    };
    ws.onmessage = (e) => {
      try {
        on_message(JSON.parse(e.data));
      } catch (err) {
        console.error("web face: a message it cannot read", err, e.data);
      }
    };
    ws.onclose = () => {
      connect_failed = true;
      face.connected = false;
      root.dataset.connected = "false";
      const delay = backoff_ms * (0.75 + 0.5 * Math.random());
      backoff_ms = Math.min(5000, backoff_ms * 2);
      setTimeout(connect, delay);
    };
    ws.onerror = () => ws.close();
  }

  // Eases towards `to`, landing on it exactly once close, so that a face at rest is always
  // drawn the same way.
  const ease = (from, to, k) => (Math.abs(to - from) < 0.005 ? to : from + (to - from) * k);

  function frame(now) {
    const target = FACES[face.emotion];
    const [v, v_start_s] = current_viseme(now);
    face.viseme = v;
    const [open, wide, round] = VISEMES[v] || VISEMES.sil;

    if (face.config.idle_motion) {
      if (now >= next_blink) {
        blink_until = now + 130;
        next_blink = now + 2000 + Math.random() * 4000;
      }
      if (now >= next_wander) {
        wander = [(Math.random() - 0.5) * 0.7, (Math.random() - 0.5) * 0.4];
        next_wander = now + 1200 + Math.random() * 2800;
      }
    } else {
      blink_until = 0;
      wander = [0, 0];
    }
    const gaze = face.gaze || { x: wander[0], y: wander[1] };
    const gx = Math.max(-1, Math.min(1, gaze.x + target.look[0]));
    const gy = Math.max(-1, Math.min(1, gaze.y + target.look[1]));

    // Faces change over ~150 ms; the mouth follows a viseme within ~40 ms, as lips do.
    const k_face = snap ? 1 : 0.18, k_mouth = snap ? 1 : 0.55, k_gaze = snap ? 1 : 0.25;
    snap = false;
    for (const key of ["brow", "tilt", "eye", "smile", "width", "rest", "brow_skew", "head"])
      drawn[key] = ease(drawn[key], target[key], k_face);
    drawn.open = ease(drawn.open, open, k_mouth);
    drawn.wide = ease(drawn.wide, wide, k_mouth);
    drawn.round = ease(drawn.round, round, k_mouth);
    drawn.gx = ease(drawn.gx, gx, k_gaze);
    drawn.gy = ease(drawn.gy, gy, k_gaze);

    draw(now < blink_until);
    // The face appears with the robot's state, so that it does not change the moment the page
    // connects; a page that cannot reach the robot shows the neutral face.
    if (!root.dataset.drawn && (state_seen || connect_failed)) root.dataset.drawn = "true";
    face.settled = Math.max(...["brow", "tilt", "eye", "smile", "width", "rest", "brow_skew", "head"].map(
      (key) => Math.abs(drawn[key] - target[key]))) === 0 && drawn.open === 0 && v === "sil" && drawn.gx === gx &&
      drawn.gy === gy;

    const p = face.playing;
    if (p && !p.moved && v !== "sil") {
      p.moved = true;
      // Wall clock (ms): when the line was published, when its speech's clock started here,
      // and this frame; viseme_start_s is when the speech meant the mouth to move.
      face.metrics.push({ speech: p.speech, viseme: v, viseme_start_s: v_start_s,
                          utterance_wall_ms: p.utterance_wall_ms, speech_start_wall_ms: performance.timeOrigin + p.t0,
                          mouth_wall_ms: performance.timeOrigin + now });
      if (face.metrics.length > 1000) face.metrics.shift();
    }
    requestAnimationFrame(frame);
  }

  function draw(blinking) {
    el("head").setAttribute("transform", `rotate(${drawn.head.toFixed(2)} 200 150)`);
    const lid = blinking ? 0.06 : Math.max(0.06, drawn.eye);
    for (const [side, dx] of [["left", -1], ["right", 1]]) {
      const eye = el("eye-" + side);
      eye.querySelector(".lid").setAttribute("transform", `scale(1 ${lid.toFixed(3)})`);
      const px = (drawn.gx * 16).toFixed(2), py = (-drawn.gy * 18).toFixed(2);
      eye.querySelector(".pupil").setAttribute("transform", `translate(${px} ${py})`);
      eye.querySelector(".glint").setAttribute("transform", `translate(${px} ${py})`);
      const x = side === "left" ? 130 : 270;
      const skew = dx * drawn.brow_skew;
      const y = 125 - 46 * Math.max(0.7, drawn.eye) - 14 + drawn.brow - skew;
      // The inner end is the one towards the nose (dx < 0 on the left eye is its outer end).
      const angle = dx * drawn.tilt;
      el("brow-" + side).setAttribute("transform", `translate(${x} ${y.toFixed(2)}) rotate(${angle.toFixed(2)})`);
    }
    const w = drawn.width * (1 + 0.25 * drawn.wide - 0.4 * drawn.round);
    const gap = Math.max(drawn.rest, drawn.open * MOUTH.open_px);
    const s = drawn.smile * (1 - 0.5 * drawn.open);
    const lx = MOUTH.x - w / 2, rx = MOUTH.x + w / 2, cy = MOUTH.y - s / 2;
    // Quadratic curves: the control points sit twice as far from the corners' line as the
    // curve's middle does.
    const upper = MOUTH.y + s - gap * 0.5, lower = MOUTH.y + s + gap * 1.5;
    mouth.setAttribute("d", `M${lx.toFixed(1)} ${cy.toFixed(1)} Q${MOUTH.x} ${upper.toFixed(1)} ${rx.toFixed(1)} ` +
      `${cy.toFixed(1)} Q${MOUTH.x} ${lower.toFixed(1)} ${lx.toFixed(1)} ${cy.toFixed(1)} Z`);
    mouth.dataset.viseme = face.viseme;
  }

  // For tests and the bench: what the page shows now.
  window.vitaFace = {
    snapshot: () => ({
      emotion: face.emotion, from: face.from, connected: face.connected, connects: face.connects,
      lines: face.lines, caption: caption.hidden ? null : caption.textContent, viseme: face.viseme,
      playing: face.playing ? face.playing.speech : null, mouth: mouth.getAttribute("d"),
      // The playing speech's clock (s) and how many visemes the page has of it.
      clock_s: face.playing ? (performance.now() - face.playing.t0) / 1000 : null,
      visemes: face.playing ? (face.speeches[face.playing.speech] || []).length : 0,
      speeches: Object.keys(face.speeches).length,
      metrics: face.metrics.slice(), history: face.history.slice(), settled: face.settled, gaze: face.gaze,
      // What is drawn, in one string: two faces that look alike have the same.
      geometry: ["mouth", "brow-left", "brow-right", "head"].map((id) => el(id).getAttribute(id === "mouth" ? "d" : "transform"))
        .concat([...document.querySelectorAll(".lid, .pupil")].map((e) => e.getAttribute("transform"))).join(" | "),
    }),
  };

  root.dataset.connected = "false";
  set_emotion("neutral", "");
  connect();
  requestAnimationFrame(frame);
})();
