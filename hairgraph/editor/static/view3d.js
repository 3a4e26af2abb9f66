// A small WebGL2 view of the preview strands over the database's head: drag to turn it,
// the wheel to zoom. No library. Frame H: millimetres, y up, the face towards +z.
"use strict";

const HairView3D = (() => {
  let gl = null, head = null, strands = null, programs = null;
  let yaw = Math.PI / 2, pitch = 0.15, zoom = 1.0, center = [0, 0, 0];  // from the right
  const HALF_HEIGHT_MM = 200;

  const HEAD_VS = `#version 300 es
    in vec3 pos; in vec3 normal; uniform mat4 mvp; uniform mat4 rot; out float shade;
    void main() {
      vec3 n = normalize((rot * vec4(normal, 0.0)).xyz);
      shade = 0.35 + 0.65 * abs(dot(n, normalize(vec3(0.3, 0.5, 1.0))));
      gl_Position = mvp * vec4(pos, 1.0);
    }`;
  const HEAD_FS = `#version 300 es
    precision mediump float; in float shade; out vec4 color;
    void main() { color = vec4(vec3(0.90, 0.80, 0.72) * shade, 1.0); }`;
  const LINE_VS = `#version 300 es
    in vec3 pos; in vec3 rgb; uniform mat4 mvp; out vec3 tint;
    void main() { tint = rgb; gl_Position = mvp * vec4(pos, 1.0); }`;
  const LINE_FS = `#version 300 es
    precision mediump float; in vec3 tint; out vec4 color;
    void main() { color = vec4(tint, 1.0); }`;

  function compile(vs, fs) {
    const program = gl.createProgram();
    for (const [type, text] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
      const shader = gl.createShader(type);
      gl.shaderSource(shader, text);
      gl.compileShader(shader);
      gl.attachShader(program, shader);
    }
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error("WebGL shaders");
    return program;
  }

  function buffer(program, name, data, size) {
    const loc = gl.getAttribLocation(program, name);
    const buf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, size, data instanceof Uint8Array ? gl.UNSIGNED_BYTE : gl.FLOAT,
                           data instanceof Uint8Array, 0, 0);
  }

  function mesh(program, attributes, indices) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    for (const [name, data, size] of attributes) buffer(program, name, data, size);
    const ibo = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    return { vao, count: indices.length };
  }

  function normals(v, f) {
    const n = new Float32Array(v.length);
    for (let i = 0; i < f.length; i += 3) {
      const [a, b, c] = [f[i] * 3, f[i + 1] * 3, f[i + 2] * 3];
      const u = [v[b] - v[a], v[b + 1] - v[a + 1], v[b + 2] - v[a + 2]];
      const w = [v[c] - v[a], v[c + 1] - v[a + 1], v[c + 2] - v[a + 2]];
      const x = u[1] * w[2] - u[2] * w[1], y = u[2] * w[0] - u[0] * w[2];
      const z = u[0] * w[1] - u[1] * w[0];
      for (const k of [a, b, c]) { n[k] += x; n[k + 1] += y; n[k + 2] += z; }
    }
    return n;
  }

  function matrices() {  // rot = rotX(pitch) rotY(yaw); mvp = ortho * rot * translate(-c)
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    const r = [cy, sp * sy, -cp * sy, 0, 0, cp, sp, 0, sy, -sp * cy, cp * cy, 0, 0, 0, 0, 1];
    const s = zoom / HALF_HEIGHT_MM, aspect = gl.canvas.width / gl.canvas.height;
    const m = r.slice();
    for (let col = 0; col < 3; col++) {
      m[col * 4] *= s / aspect; m[col * 4 + 1] *= s; m[col * 4 + 2] *= -0.4 / HALF_HEIGHT_MM;
    }
    for (let row = 0; row < 3; row++) {
      m[12 + row] = -(m[row] * center[0] + m[4 + row] * center[1] + m[8 + row] * center[2]);
    }
    m[13] += 0.25;  // the head above the middle: hair hangs
    return { mvp: new Float32Array(m), rot: new Float32Array(r) };
  }

  function draw() {
    if (!gl) return;
    gl.viewport(0, 0, gl.canvas.width, gl.canvas.height);
    gl.clearColor(0.96, 0.96, 0.96, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    const { mvp, rot } = matrices();
    for (const [item, program] of [[head, programs.head], [strands, programs.line]]) {
      if (!item) continue;
      gl.useProgram(program);
      gl.uniformMatrix4fv(gl.getUniformLocation(program, "mvp"), false, mvp);
      const rl = gl.getUniformLocation(program, "rot");
      if (rl) gl.uniformMatrix4fv(rl, false, rot);
      gl.bindVertexArray(item.vao);
      gl.drawElements(item === head ? gl.TRIANGLES : gl.LINES, item.count, gl.UNSIGNED_INT, 0);
    }
    gl.bindVertexArray(null);
  }

  function init(canvas) {
    gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: true });
    if (!gl) return false;
    programs = { head: compile(HEAD_VS, HEAD_FS), line: compile(LINE_VS, LINE_FS) };
    let drag = null;
    canvas.addEventListener("pointerdown", (e) => {
      drag = [e.clientX, e.clientY, yaw, pitch];
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      yaw = drag[2] + (e.clientX - drag[0]) * 0.01;
      pitch = Math.max(-1.4, Math.min(1.4, drag[3] + (e.clientY - drag[1]) * 0.01));
      draw();
    });
    canvas.addEventListener("pointerup", () => { drag = null; });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      zoom = Math.max(0.5, Math.min(4, zoom * Math.exp(-e.deltaY * 0.001)));
      draw();
    }, { passive: false });
    return true;
  }

  function setHead(vertices, faces, c) {
    center = c;
    head = mesh(programs.head, [["pos", vertices, 3], ["normal", normals(vertices, faces), 3]],
                faces);
    draw();
  }

  function setStrands(points, perStrand, colors) {  // points (S k 3), colors (S 3) uint8
    const count = points.length / 3 / perStrand;
    const rgb = new Uint8Array(count * perStrand * 3);
    for (let s = 0; s < count; s++) {
      for (let j = 0; j < perStrand; j++) rgb.set(colors.subarray(3 * s, 3 * s + 3),
                                                   3 * (s * perStrand + j));
    }
    const idx = new Uint32Array(count * (perStrand - 1) * 2);
    let n = 0;
    for (let s = 0; s < count; s++) {
      for (let j = 0; j < perStrand - 1; j++) {
        idx[n++] = s * perStrand + j;
        idx[n++] = s * perStrand + j + 1;
      }
    }
    strands = mesh(programs.line, [["pos", points, 3], ["rgb", rgb, 3]], idx);
    draw();
  }

  return { init, setHead, setStrands };
})();
window.HairView3D = HairView3D;
