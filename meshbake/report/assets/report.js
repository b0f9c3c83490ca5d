/* meshbake report pages: classic script (no modules, no fetch), so the page works from file://.
 * Data comes from scripts beside the page: window.MESHBAKE_PAGE (a bake) or window.MESHBAKE_BATCH
 * (a batch), and, loaded only when the 3D view opens, window.MESHBAKE_ASSETS[key] (base64 GLBs). */
(function () {
  "use strict";
  var MB = window.MB = {};
  var errors = [];

  function fail(msg) {
    errors.push(String(msg));
    if (window.console) console.error("JSERROR: " + msg);
    document.title = "JSERROR: " + errors.join(" | ");
    var box = document.getElementById("errors");
    if (box) { box.textContent = errors.join("\n"); box.hidden = false; }
  }
  window.addEventListener("error", function (e) { fail(e.message + " (" + (e.filename || "") + ":" + e.lineno + ")"); });
  window.addEventListener("unhandledrejection", function (e) { fail("promise: " + (e.reason && e.reason.message || e.reason)); });
  MB.fail = fail;

  function el(tag, attrs, text) {
    var e = document.createElement(tag);
    for (var k in (attrs || {})) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function fmt(v, digits) {
    if (v === null || v === undefined) return "-";
    if (typeof v === "number") return Number.isInteger(v) ? v.toLocaleString("en") : v.toPrecision(digits || 4);
    if (typeof v === "object") return JSON.stringify(v);
    return String(v);
  }
  function pct(v) { return typeof v === "number" ? (100 * v).toFixed(2) + "%" : "-"; }
  function table(rows) {
    var t = el("table", {"class": "kv"});
    rows.forEach(function (r) {
      var tr = el("tr"); tr.appendChild(el("th", {}, r[0])); tr.appendChild(el("td", {}, fmt(r[1])));
      t.appendChild(tr);
    });
    return t;
  }
  function params() {
    var out = {};
    location.hash.replace(/^#/, "").split("&").forEach(function (p) {
      if (!p) return;
      var kv = p.split("="); out[decodeURIComponent(kv[0])] = kv.length > 1 ? decodeURIComponent(kv[1]) : "1";
    });
    return out;
  }
  function vec(s, fallback) {
    if (!s) return fallback;
    var v = s.split(",").map(Number);
    return v.length === 3 && v.every(isFinite) ? v : fallback;
  }
  function loadScript(src) {
    return new Promise(function (resolve, reject) {
      var s = el("script", {src: src});
      s.onload = resolve;
      s.onerror = function () { reject(new Error("cannot load " + src)); };
      document.head.appendChild(s);
    });
  }
  function decode64(s) {
    var bin = atob(s), out = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out.buffer;
  }

  /* ---------------------------------------------------------------- zoomable images */
  function zoomable(img) {
    img.addEventListener("click", function () {
      var over = el("div", {"class": "zoom"}), big = el("img", {src: img.src, alt: img.alt});
      var s = 1, x = 0, y = 0, drag = null;
      function apply() { big.style.transform = "translate(" + x + "px," + y + "px) scale(" + s + ")"; }
      over.appendChild(big);
      over.appendChild(el("div", {"class": "hint"}, img.alt + ": wheel to zoom, drag to pan, click outside or Esc to close"));
      over.addEventListener("wheel", function (e) { e.preventDefault(); s = Math.max(0.25, Math.min(64, s * (e.deltaY < 0 ? 1.25 : 0.8))); apply(); });
      big.addEventListener("mousedown", function (e) { e.preventDefault(); drag = [e.clientX - x, e.clientY - y]; });
      over.addEventListener("mousemove", function (e) { if (drag) { x = e.clientX - drag[0]; y = e.clientY - drag[1]; apply(); } });
      over.addEventListener("mouseup", function () { drag = null; });
      over.addEventListener("click", function (e) { if (e.target === over) over.remove(); });
      document.addEventListener("keydown", function esc(e) { if (e.key === "Escape") { over.remove(); document.removeEventListener("keydown", esc); } });
      document.body.appendChild(over);
    });
  }

  /* ---------------------------------------------------------------- the bake page */
  function figures(r) {
    var rows = [["rays", r.rays], ["samples", r.samples], ["hit fraction", pct(r.hit_fraction)],
                ["coverage", pct(r.coverage)], ["missed chart texels", r.misses],
                ["ray distance", fmt(r.ray_distance) + " (" + (r.ray_distance_source || "?") + ")"],
                ["low", r.low ? r.low.vertices + " vertices, " + r.low.faces + " faces" : "-"],
                ["high", r.high ? r.high.vertices + " vertices, " + r.high.faces + " faces" : "-"]];
    var t = r.timings_s || {};
    Object.keys(t).forEach(function (k) { rows.push(["time: " + k, fmt(t[k]) + " s"]); });
    return table(rows);
  }
  function mapCard(m) {
    var card = el("figure", {"class": "map", "data-map": m.name});
    if (m.file && !m.note) {
      var img = el("img", {src: m.file, alt: m.name, loading: "lazy"});
      zoomable(img); card.appendChild(img);
    } else card.appendChild(el("div", {"class": "nothumb"}, m.note || "no file"));
    var cap = el("figcaption");
    cap.appendChild(el("b", {}, m.name.replace(/_/g, "-")));
    var lines = [m.file];
    if (m.size) lines.push(m.size[0] + "x" + m.size[1] + ", " + m.channels + " channel" + (m.channels > 1 ? "s" : "") + ", " + m.bits + "-bit");
    else if (m.bits) lines.push(m.bits + "-bit float");
    if (m.range) lines.push("stored range " + m.range.map(function (r) { return r[0].toFixed(3) + ".." + r[1].toFixed(3); }).join(" / "));
    Object.keys(m.physical || {}).forEach(function (k) { lines.push(k + " " + fmt(m.physical[k][0]) + " .. " + fmt(m.physical[k][1])); });
    Object.keys(m.entry || {}).forEach(function (k) { if (typeof m.entry[k] !== "object") lines.push(k + ": " + fmt(m.entry[k])); });
    lines.forEach(function (l) { cap.appendChild(el("div", {}, l)); });
    card.appendChild(cap);
    return card;
  }
  function qaSection(qa) {
    var sec = el("section", {id: "qa"});
    sec.appendChild(el("h2", {}, "QA"));
    var f = qa.figures || {}, rows = [];
    Object.keys(f).forEach(function (k) { rows.push([k.replace(/_/g, " "), f[k]]); });
    if (rows.length) sec.appendChild(table(rows));
    var flags = el("ul", {"class": "flags"});
    (qa.flags || []).forEach(function (x) { flags.appendChild(el("li", {}, x)); });
    if ((qa.flags || []).length) sec.appendChild(flags);
    if (qa.sheet) {
      var img = el("img", {src: qa.sheet, alt: "QA sheet and heat maps", "class": "sheet", loading: "lazy"});
      zoomable(img); sec.appendChild(img);
    } else sec.appendChild(el("p", {"class": "note"}, "no QA sheet (bake with --qa for the heat maps)"));
    return sec;
  }
  MB.bakePage = function () {
    var d = window.MESHBAKE_PAGE, r = d.report, main = document.getElementById("main");
    var p = params();
    if (p.viewer) document.body.classList.add("viewer-only");
    document.getElementById("title").textContent = d.stem;
    var head = el("section", {id: "figures"});
    head.appendChild(el("h2", {}, "Figures"));
    head.appendChild(figures(r));
    var warn = el("ul", {"class": "warnings"});
    (r.warnings || []).forEach(function (w) { warn.appendChild(el("li", {}, w)); });
    head.appendChild(el("h3", {}, (r.warnings || []).length + " warning" + ((r.warnings || []).length === 1 ? "" : "s")));
    head.appendChild(warn);
    var maps = el("section", {id: "maps"});
    maps.appendChild(el("h2", {}, "Maps"));
    var grid = el("div", {"class": "grid"});
    d.maps.forEach(function (m) { grid.appendChild(mapCard(m)); });
    maps.appendChild(grid);
    var view = el("section", {id: "view"});
    view.appendChild(el("h2", {}, "3D view"));
    main.appendChild(view); main.appendChild(head); main.appendChild(maps); main.appendChild(qaSection(d.qa));
    var settings = el("details"); settings.appendChild(el("summary", {}, "settings"));
    settings.appendChild(table(Object.keys(r.settings || {}).map(function (k) { return [k, r.settings[k]]; })));
    main.appendChild(settings);
    if (d.assets && d.glb) new Viewer(view, d, p); else view.appendChild(el("p", {"class": "note"}, "no GLB beside the report"));
  };

  /* ---------------------------------------------------------------- the 3D view */
  var SLOTS = [["map", "base colour"], ["normalMap", "normal"], ["aoMap", "occlusion"],
               ["roughnessMap", "roughness"], ["metalnessMap", "metallic"], ["emissiveMap", "emissive"]];
  var NEUTRAL = {color: 0xaaaaaa, roughness: 0.7, metalness: 0.0};

  function Viewer(section, data, p) {
    var self = this;
    this.p = p;
    var bar = el("div", {"class": "controls"});
    var wrap = el("div", {"class": "canvas"});
    this.canvas = el("canvas", {id: "viewer"});
    wrap.appendChild(this.canvas);
    this.slider = el("input", {type: "range", min: "0", max: "1", step: "0.001", value: "0.5", "class": "split"});
    section.appendChild(bar); section.appendChild(wrap); section.appendChild(this.slider);
    this.bar = bar;
    this.status = el("span", {"class": "status"}, "loading the GLB ...");
    bar.appendChild(this.status);
    var keys = data.assets;
    loadScript(keys.script).then(function () {
      var a = (window.MESHBAKE_ASSETS || {})[keys.key];
      if (!a) throw new Error(keys.script + " holds no asset " + keys.key);
      self.start(a, data);
    }).catch(function (e) { fail(e.message || e); });
  }
  Viewer.prototype.start = function (a, data) {
    var self = this, p = this.p;
    var r = this.renderer = new THREE.WebGLRenderer({canvas: this.canvas, antialias: true, preserveDrawingBuffer: true});
    r.setPixelRatio(1);
    r.outputEncoding = THREE.sRGBEncoding;
    r.setClearColor(0x2b2f36, 1);
    this.low = new THREE.Scene(); this.high = new THREE.Scene();
    this.lights = [];
    [this.low, this.high].forEach(function (s) {
      var d = new THREE.DirectionalLight(0xffffff, 0.8), h = new THREE.AmbientLight(0xffffff, 0.15);
      s.add(d); s.add(d.target); s.add(h); self.lights.push(d);
    });
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.001, 1000);
    this.mode = p.mode || "low";
    var loader = new THREE.GLTFLoader();
    loader.parse(decode64(a.low), "", function (gltf) {
      self.lowRoot = gltf.scene;
      self.low.add(gltf.scene);
      self.meshes = [];
      gltf.scene.traverse(function (o) { if (o.isMesh) self.meshes.push(o); });
      self.material = self.meshes[0].material;
      self.saved = {};
      SLOTS.forEach(function (s) { self.saved[s[0]] = self.material[s[0]]; });
      self.savedFactors = {color: self.material.color.clone(), roughness: self.material.roughness,
                           metalness: self.material.metalness, emissive: self.material.emissive.clone()};
      if (a.high) loader.parse(decode64(a.high), "", function (h) {
        h.scene.traverse(function (o) { if (o.isMesh) o.material = new THREE.MeshStandardMaterial(NEUTRAL); });
        self.high.add(h.scene); self.hasHigh = true; self.ready(a, data);
      }, function (e) { fail("high GLB: " + (e.message || e)); });
      else { self.hasHigh = false; self.ready(a, data); }
    }, function (e) { fail("low GLB: " + (e.message || e)); });
  };
  Viewer.prototype.ready = function (a, data) {
    var self = this, p = this.p;
    var box = new THREE.Box3().setFromObject(this.lowRoot), sphere = box.getBoundingSphere(new THREE.Sphere());
    var dir = new THREE.Vector3().fromArray(vec(p.eye, [1.2, 0.9, 2.6])).normalize();
    var dist = sphere.radius / Math.sin(THREE.MathUtils.degToRad(this.camera.fov / 2)) * 1.05;
    this.camera.position.copy(sphere.center).addScaledVector(dir, dist);
    this.camera.near = dist / 100; this.camera.far = dist * 10; this.camera.updateProjectionMatrix();
    this.controls = new THREE.OrbitControls(this.camera, this.canvas);
    this.controls.target.copy(sphere.center); this.controls.update();
    this.controls.addEventListener("change", function () { self.draw(); });
    this.light = new THREE.Vector3().fromArray(vec(p.light, [-0.4, 0.6, 0.7])).normalize();
    this.centre = sphere.center; this.radius = sphere.radius;
    this.textures = {};
    var want = p.maps === undefined ? null : p.maps === "none" ? [] : p.maps.split(",");
    this.enabled = {};
    SLOTS.forEach(function (s) { self.enabled[s[0]] = !!self.saved[s[0]] && (!want || want.indexOf(s[1]) >= 0 || want.indexOf(s[0]) >= 0); });
    this.controlsUI(a, data);
    this.apply();
    window.addEventListener("resize", function () { self.draw(); });
    this.slider.addEventListener("input", function () { self.draw(); });
    this.status.textContent = data.high_note || "";
    this.draw();
    document.body.setAttribute("data-viewer", "rendered");
  };
  Viewer.prototype.controlsUI = function (a, data) {
    var self = this, bar = this.bar;
    var modes = el("select", {"class": "mode"});
    [["low", "low with its maps"], ["high", "high"], ["split", "slider: low | high"], ["side", "side by side"]].forEach(function (m) {
      var o = el("option", {value: m[0]}, m[1]); if (m[0] === self.mode) o.selected = true; modes.appendChild(o);
    });
    modes.addEventListener("change", function () { self.mode = modes.value; self.draw(); });
    bar.appendChild(modes);
    SLOTS.forEach(function (s) {
      if (!self.saved[s[0]]) return;
      var lab = el("label"), box = el("input", {type: "checkbox", "data-slot": s[1]});
      box.checked = self.enabled[s[0]];
      box.addEventListener("change", function () { self.enabled[s[0]] = box.checked; self.apply(); self.draw(); });
      lab.appendChild(box); lab.appendChild(document.createTextNode(" " + s[1])); bar.appendChild(lab);
    });
    var show = el("select", {"class": "show"});
    show.appendChild(el("option", {value: ""}, "lit material"));
    Object.keys(a.maps || {}).forEach(function (k) { show.appendChild(el("option", {value: k}, k.replace(/_/g, "-") + " (unlit)")); });
    show.addEventListener("change", function () { self.showMap(show.value, a); });
    bar.appendChild(show);
    var az = Math.atan2(this.light.x, this.light.z), elv = Math.asin(this.light.y);
    function angle(label, value, lo, hi, set) {
      var lab = el("label", {}, label + " "), s = el("input", {type: "range", min: lo, max: hi, step: "1", value: Math.round(value)});
      s.addEventListener("input", function () { set(+s.value); self.draw(); });
      lab.appendChild(s); bar.appendChild(lab);
    }
    function setLight() { self.light.set(Math.cos(elv) * Math.sin(az), Math.sin(elv), Math.cos(elv) * Math.cos(az)); }
    angle("light azimuth", THREE.MathUtils.radToDeg(az), -180, 180, function (v) { az = THREE.MathUtils.degToRad(v); setLight(); });
    angle("elevation", THREE.MathUtils.radToDeg(elv), -89, 89, function (v) { elv = THREE.MathUtils.degToRad(v); setLight(); });
  };
  Viewer.prototype.apply = function () {
    /* A slot switched off (or never baked) shows the neutral factor the high is drawn with, so low and high
     * differ only by what the maps switched on add. */
    var m = this.material, on = this.enabled, f = this.savedFactors, self = this;
    SLOTS.forEach(function (s) { m[s[0]] = on[s[0]] ? self.saved[s[0]] : null; });
    if (on.map) m.color.copy(f.color); else m.color.set(NEUTRAL.color);
    m.roughness = on.roughnessMap ? f.roughness : NEUTRAL.roughness;
    m.metalness = on.metalnessMap ? f.metalness : NEUTRAL.metalness;
    m.emissive.copy(on.emissiveMap ? f.emissive : new THREE.Color(0, 0, 0));
    m.needsUpdate = true;
  };
  Viewer.prototype.showMap = function (name, a) {
    var self = this;
    if (!name) { this.meshes.forEach(function (o) { o.material = self.material; }); this.draw(); return; }
    if (!this.textures[name]) {
      var t = new THREE.TextureLoader().load(a.maps[name], function () { self.draw(); });
      t.flipY = false; t.encoding = THREE.sRGBEncoding;
      this.textures[name] = new THREE.MeshBasicMaterial({map: t});
    }
    this.meshes.forEach(function (o) { o.material = self.textures[name]; });
    this.draw();
  };
  Viewer.prototype.draw = function () {
    var r = this.renderer, c = this.canvas, w = c.clientWidth, h = c.clientHeight, self = this;
    if (c.width !== w || c.height !== h) r.setSize(w, h, false);
    this.lights.forEach(function (l) {
      l.position.copy(self.centre).addScaledVector(self.light, self.radius * 4); l.target.position.copy(self.centre);
    });
    var mode = this.hasHigh ? this.mode : "low";
    r.setScissorTest(true);
    function pass(scene, x, y, vw, vh, sx, sw, aspect) {
      self.camera.aspect = aspect; self.camera.updateProjectionMatrix();
      r.setViewport(x, y, vw, vh); r.setScissor(sx, y, sw, vh); r.render(scene, self.camera);
    }
    this.slider.style.display = mode === "split" ? "" : "none";
    if (mode === "side") {
      var half = Math.floor(w / 2);
      pass(this.low, 0, 0, half, h, 0, half, half / h);
      pass(this.high, half, 0, w - half, h, half, w - half, (w - half) / h);
    } else if (mode === "split") {
      var sx = Math.round(w * this.slider.value);
      pass(this.low, 0, 0, w, h, 0, sx, w / h);
      pass(this.high, 0, 0, w, h, sx, w - sx, w / h);
    } else pass(mode === "high" ? this.high : this.low, 0, 0, w, h, 0, w, w / h);
  };
  MB.Viewer = Viewer;

  /* ---------------------------------------------------------------- the batch page */
  var COLUMNS = [["thumb", "", null], ["id", "asset", "str"], ["status", "status", "str"], ["wall_s", "time (s)", "num"],
                 ["hit_fraction", "hit", "num"], ["warnings", "warnings", "num"], ["flags", "QA flags", "num"]];
  function rank(a) { return a.status === "failed" ? 0 : (a.flags || []).length ? 1 : 2; }
  function cell(a, key) {
    if (key === "thumb") return a.thumb ? "<img loading=\"lazy\" src=\"" + esc(a.thumb) + "\" alt=\"\">" : "";
    if (key === "id") return a.page ? "<a href=\"" + esc(a.page) + "\">" + esc(a.id) + "</a>" : esc(a.id);
    if (key === "status") return "<span class=\"st-" + esc(a.status) + "\">" + esc(a.status) + "</span>" + (a.reason && a.status !== "baked" ? "<div class=\"reason\">" + esc(a.reason) + "</div>" : "");
    if (key === "wall_s") return typeof a.wall_s === "number" ? a.wall_s.toFixed(2) : "-";
    if (key === "hit_fraction") return pct(a.hit_fraction);
    if (key === "warnings") return (a.warnings || []).length ? "<span title=\"" + esc(a.warnings.join("\n")) + "\">" + a.warnings.length + "</span>" : "0";
    if (key === "flags") return (a.flags || []).map(esc).join("<br>");
    return "";
  }
  function esc(s) { return String(s).replace(/[&<>"]/g, function (c) { return {"&": "&amp;", "<": "&lt;", ">": "&gt;", "\"": "&quot;"}[c]; }); }
  function sortValue(a, key) {
    var v = a[key];
    if (key === "warnings" || key === "flags") return (v || []).length;
    return v === undefined || v === null ? -Infinity : v;
  }
  MB.batchPage = function () {
    var d = window.MESHBAKE_BATCH, main = document.getElementById("main");
    document.getElementById("title").textContent = "batch: " + d.counts.total + " assets";
    var c = d.counts;
    main.appendChild(el("p", {"class": "counts"}, c.baked + " baked, " + c.failed + " failed, " + c.skipped + " skipped, " +
      c.unpaired + " unpaired; " + (d.flagged || 0) + " flagged by QA; " + fmt(d.timings_s && d.timings_s.total) + " s"));
    (d.warnings || []).forEach(function (w) { main.appendChild(el("p", {"class": "warn"}, w)); });
    var t = el("table", {"class": "assets", id: "assets"}), thead = el("thead"), tr = el("tr"), tbody = el("tbody");
    var order = {key: null, dir: 1}, assets = d.assets.slice();
    function render() {
      assets.sort(function (a, b) {
        if (!order.key) return rank(a) - rank(b) || (a.id < b.id ? -1 : a.id > b.id ? 1 : 0);
        var x = sortValue(a, order.key), y = sortValue(b, order.key);
        return (x < y ? -1 : x > y ? 1 : 0) * order.dir || (a.id < b.id ? -1 : 1);
      });
      tbody.innerHTML = assets.map(function (a) {
        return "<tr data-id=\"" + esc(a.id) + "\" class=\"r-" + esc(a.status) + ((a.flags || []).length ? " flagged" : "") + "\">" +
          COLUMNS.map(function (col) { return "<td>" + cell(a, col[0]) + "</td>"; }).join("") + "</tr>";
      }).join("");
    }
    COLUMNS.forEach(function (col) {
      var th = el("th", {}, col[1]);
      if (col[2]) {
        th.className = "sortable";
        th.addEventListener("click", function () {
          order.dir = order.key === col[0] ? -order.dir : 1; order.key = col[0]; render();
        });
      }
      tr.appendChild(th);
    });
    thead.appendChild(tr); t.appendChild(thead); t.appendChild(tbody); main.appendChild(t);
    render();
    document.body.setAttribute("data-table", "rendered");
  };
})();
