"""The replay page: one self-contained HTML file (inline SVG, CSS and plain JavaScript).

The map (sectors, passages and their hazards, the base, radio halos, robot markers)
is drawn here as static SVG; the script only moves markers and toggles classes as
time changes, from the timeline embedded as JSON (``ctaf.report.replay``). No library,
no network. DOM hooks for scripts and tests: each robot marker is the element with
``data-robot="<id>"`` and ``data-x``/``data-y`` (metres, at the current time); the slider
is ``#time``; ``#reward`` shows the reported total; ``window.ctafReplay`` has
``setTime(t)``, ``time()``, ``play()``, ``pause()`` and ``duration``.
"""

from __future__ import annotations

import json
from html import escape
from pathlib import Path

HAZARD_STYLE = {  # type: (colour, glyph, legend)
    "stairs": ("#e67e22", "S", "stairs"),
    "rubble": ("#8d5524", "R", "rubble"),
    "shaft": ("#8e44ad", "V", "vertical shaft"),
    "passage": ("#c0392b", "N", "narrow passage"),
    "slope": ("#7d8b1a", "/", "slope"),
}
ROBOT_COLOUR = {"wheeled": "#1f6fd1", "legged": "#16a34a", "flying": "#d9480f"}
TERRAIN_FILL = {"tunnel": "#9aa5b1", "urban": "#b7a58f", "cave": "#a3967a"}
SPEEDS = (1, 2, 5, 10, 20, 50, 100)


def _f(x: float) -> str:
    return f"{x:.3f}".rstrip("0").rstrip(".")


def _robot_shape(rtype: str, u: float) -> str:
    s = 1.35 * u
    if rtype == "wheeled":
        return (f'<rect class="body" x="{_f(-s)}" y="{_f(-s)}" width="{_f(2 * s)}" '
                f'height="{_f(2 * s)}" rx="{_f(0.3 * s)}"/>')
    if rtype == "legged":
        return (f'<path class="body" d="M0 {_f(-1.3 * s)} L{_f(1.2 * s)} {_f(0.9 * s)} '
                f'L{_f(-1.2 * s)} {_f(0.9 * s)} Z"/>')
    return (f'<path class="body" d="M0 {_f(-1.3 * s)} L{_f(1.3 * s)} 0 L0 {_f(1.3 * s)} '
            f'L{_f(-1.3 * s)} 0 Z"/><circle class="rotor" r="{_f(0.45 * s)}"/>')


def _svg(tl: dict) -> tuple[str, float]:
    """The map as SVG (top view, y up) and its size unit (metres)."""
    m = tl["map"]
    sectors, passages = m["sectors"], m["passages"]
    xs = [s[1] for s in sectors] + [m["base"][0]]
    ys = [s[2] for s in sectors] + [m["base"][1]]
    span = max(max(xs) - min(xs), max(ys) - min(ys), 20.0)
    u = span / 110.0
    pad = 0.05 * span + 4 * u
    vb = (min(xs) - pad, -max(ys) - pad, max(xs) - min(xs) + 2 * pad, max(ys) - min(ys) + 2 * pad)
    box = " ".join(_f(v) for v in vb)
    out = [f'<svg id="map" xmlns="http://www.w3.org/2000/svg" viewBox="{box}" '
           f'data-viewbox="{box}" data-u="{_f(u)}" style="--u:{_f(u)}">']
    out.append('<g id="halos">')
    for i, s in enumerate(sectors):
        out.append(f'<circle class="halo" data-s="{i}" cx="{_f(s[1])}" cy="{_f(-s[2])}" '
                   f'r="{_f(2.2 * u)}"/>')
    out.append('</g><g id="passages">')
    collapsing = {p for _, p in tl["collapses"]}
    for k, (a, b, htype, text) in enumerate(passages):
        sa, sb = sectors[a], sectors[b]
        cls = "passage" + (f" hz-{htype}" if htype in HAZARD_STYLE else "")
        title = f"{sa[0]}–{sb[0]}: {text if htype != 'none' else 'plain passage'}"
        out.append(f'<line class="{cls}" data-p="{k}" x1="{_f(sa[1])}" y1="{_f(-sa[2])}" '
                   f'x2="{_f(sb[1])}" y2="{_f(-sb[2])}"><title>{escape(title)}</title></line>')
    out.append('</g><g id="hazards">')
    for k, (a, b, htype, text) in enumerate(passages):
        sa, sb = sectors[a], sectors[b]
        mx, my = (sa[1] + sb[1]) / 2, -(sa[2] + sb[2]) / 2
        if htype in HAZARD_STYLE:
            colour, glyph, _ = HAZARD_STYLE[htype]
            out.append(f'<g class="hazard" transform="translate({_f(mx)} {_f(my)})"><title>'
                       f'{escape(sa[0])}–{escape(sb[0])}: {escape(text)}</title>'
                       f'<circle r="{_f(1.05 * u)}" fill="{colour}"/><text class="hglyph" '
                       f'dy="{_f(0.4 * u)}">{glyph}</text></g>')
        if k in collapsing:
            d = 1.3 * u
            out.append(f'<path class="collapse-x" data-p="{k}" d="M{_f(mx - d)} {_f(my - d)} '
                       f'L{_f(mx + d)} {_f(my + d)} M{_f(mx - d)} {_f(my + d)} L{_f(mx + d)} '
                       f'{_f(my - d)}"/>')
    out.append('</g><g id="sectors">')
    labels = len(sectors) <= 60
    for i, (sid, x, y, terrain) in enumerate(sectors):
        out.append(f'<circle class="sector t-{escape(terrain)}" data-s="{i}" cx="{_f(x)}" '
                   f'cy="{_f(-y)}" r="{_f(0.95 * u)}"><title>{escape(sid)} ({escape(terrain)})</title></circle>')
        if labels:
            out.append(f'<text class="slabel" x="{_f(x + 1.2 * u)}" y="{_f(-y - 1.2 * u)}">'
                       f'{escape(sid)}</text>')
    bx, by = m["base"]
    b = 1.8 * u
    out.append(f'</g><g id="base" transform="translate({_f(bx)} {_f(-by)})"><title>base station'
               f'</title><path d="M{_f(-b)} {_f(b)} L{_f(-b)} {_f(-0.3 * b)} L0 {_f(-1.3 * b)} '
               f'L{_f(b)} {_f(-0.3 * b)} L{_f(b)} {_f(b)} Z"/><text class="blabel" '
               f'y="{_f(2.1 * b)}">base</text></g>')
    out.append('<g id="relays">')
    for j, (t, k, rid) in enumerate(tl.get("relays", [])):
        x, y, r = sectors[k][1], sectors[k][2], 0.9 * u
        out.append(f'<path class="relay" data-k="{j}" d="M{_f(x)} {_f(-y - 2 * r)} L{_f(x + r)} '
                   f'{_f(-y)} L{_f(x - r)} {_f(-y)} Z"><title>relay dropped by {escape(rid)} '
                   f'in {escape(sectors[k][0])} at {t:g} s</title></path>')
    out.append('</g><g id="links">')
    for j, (t, rid, x, y) in enumerate(tl["links"]):
        out.append(f'<line class="link" data-l="{j}" x1="{_f(x)}" y1="{_f(-y)}" x2="{_f(bx)}" '
                   f'y2="{_f(-by)}"/>')
    out.append('</g><g id="robots">')
    for r in tl["robots"]:
        x, y = r["start"]
        c = 1.9 * u
        rid = escape(r["id"])
        out.append(f'<g class="robot r-{r["type"]}" data-robot="{rid}" data-x="{_f(x)}" '
                   f'data-y="{_f(y)}" transform="translate({_f(x)} {_f(-y)})" '
                   f'style="--c:{ROBOT_COLOUR[r["type"]]}"><title>{rid} ({r["type"]})</title>'
                   f'<circle class="ring" r="{_f(2.6 * u)}"/>{_robot_shape(r["type"], u)}'
                   f'<path class="cross" d="M{_f(-c)} {_f(-c)} L{_f(c)} {_f(c)} M{_f(-c)} {_f(c)} '
                   f'L{_f(c)} {_f(-c)}"/><text class="rlabel" x="{_f(2.0 * u)}" y="{_f(-1.6 * u)}">'
                   f'{escape(r["id"])}</text><text class="rglyph" x="{_f(2.0 * u)}" '
                   f'y="{_f(1.1 * u)}"></text></g>')
    out.append("</g></svg>")
    return "".join(out), u


def _ticks(tl: dict) -> str:
    """A strip under the slider: one tick per event, loss and report."""
    d = max(tl["duration"], 1e-9)
    marks = [f'<line class="tick k-{kind}" x1="{_f(1000 * t / d)}" x2="{_f(1000 * t / d)}" '
             f'y1="0" y2="10"><title>{_clock(t)} {escape(text)}</title></line>'
             for t, kind, text in tl["events"]]
    return ('<svg id="ticks" viewBox="0 0 1000 10" preserveAspectRatio="none">'
            + "".join(marks) + "</svg>")


def _clock(t: float) -> str:
    t = int(round(t))
    return f"{t // 60}:{t % 60:02d}"


def _legend(tl: dict) -> str:
    items = [f'<li><span class="sw hz" style="background:{c}">{g}</span>{escape(name)}</li>'
             for c, g, name in HAZARD_STYLE.values()]
    robots = [f'<li><span class="sw" style="background:{c}"></span>{t} '
              f'({"square" if t == "wheeled" else "triangle" if t == "legged" else "diamond"})</li>'
              for t, c in ROBOT_COLOUR.items()]
    terr = [f'<li><span class="sw round" style="background:{c}"></span>{t}</li>'
            for t, c in TERRAIN_FILL.items()]
    return ("<ul class='legend'>" + "".join(items) + "</ul><ul class='legend'>" + "".join(robots)
            + "<li><span class='sw halo'></span>in radio range of the base</li>"
            + ("<li><span class='sw relay'>▲</span>dropped relay</li>" if tl.get("relays") else "")
            + "<li><span class='sw link'></span>report reaching the base</li>"
            + "<li><span class='sw cross'>✕</span>lost / stopped robot</li></ul>"
            + "<ul class='legend'>" + "".join(terr)
            + "<li><span class='sw round lv1'></span>passed</li>"
            + "<li><span class='sw round lv2'></span>searched</li></ul>")


def _team_rows(tl: dict) -> str:
    rows = []
    for r in tl["robots"]:
        rows.append(f'<tr data-row="{escape(r["id"])}"><td><span class="sw" style="background:'
                    f'{ROBOT_COLOUR[r["type"]]}"></span></td><td class="rid">{escape(r["id"])}'
                    f'</td><td class="act"></td><td class="st"></td><td class="fd">0</td></tr>')
    return "".join(rows)


def render_page(tl: dict) -> str:
    """The replay page's HTML for timeline ``tl``."""
    svg, u = _svg(tl)
    data = json.dumps(tl, separators=(",", ":"), ensure_ascii=False)
    data = data.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    wanted = tl["duration"] / 60.0
    default = min(SPEEDS, key=lambda s: abs(s - wanted))
    speeds = "".join(f'<option value="{s}"{" selected" if s == default else ""}>{s}×</option>'
                     for s in SPEEDS)
    title = f"ctaf replay: {tl['scenario']} ({tl['policy']})"
    end = tl["end"]
    summary = (f"{len(tl['robots'])} robots, {len(tl['map']['sectors'])} sectors, "
               f"{tl['duration']:g} s; ended: {end['reason']}; reward {end['reward']}, "
               f"{end['failures']} robot(s) lost")
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><link rel="icon" href="data:,">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{escape(title)}</title>
<style>{CSS}</style></head>
<body>
<header><div class="title"><b>{escape(tl['scenario'])}</b> · policy <b>{escape(tl['policy'])}</b>
 · {escape(tl['log'])} <span class="muted">({escape(summary)})</span></div>
<div class="controls"><button id="play" type="button" title="play / pause (space)">▶ play</button>
<div class="slider"><input id="time" type="range" min="0" max="{tl['duration']}" step="0.1" value="0"
 aria-label="mission time">{_ticks(tl)}</div>
<span id="clock">0:00 / {_clock(tl['duration'])}</span>
<label>speed <select id="speed">{speeds}</select></label></div></header>
<main><div id="mapwrap">{svg}<div id="banner" hidden></div><div id="outage" hidden></div>
<div class="hint">wheel: zoom · drag: pan · double-click: reset · click a robot: its history</div></div>
<aside>
<section><h2>Team</h2><table id="team"><thead><tr><th></th><th>robot</th><th>doing</th><th>status</th>
<th title="artifacts found (carried, not yet reported)">found</th></tr></thead><tbody>{_team_rows(tl)}</tbody></table>
<p class="score">reported <span id="reward">0</span> · found <span id="found">0</span>
 <span class="muted">(final reward {end['reward']})</span></p></section>
<section><h2>Supervisor <span class="muted">(capacity {tl['supervisor']['capacity']})</span></h2>
<p>guiding: <span id="sup-guiding">nobody</span></p><p>waiting: <span id="sup-queue">nobody</span></p></section>
<section><h2>Events</h2><ol id="events" reversed></ol></section>
<section><h2 id="hist-title">Robot history</h2><ol id="history"><li class="muted">click a robot on the map</li></ol></section>
<section><h2>Legend</h2>{_legend(tl)}</section>
</aside></main>
<script id="replay-data" type="application/json">{data}</script>
<script>{JS}</script>
</body></html>
"""


def write_page(tl: dict, path: str | Path) -> None:
    """Write the replay page for timeline ``tl`` to ``path``."""
    Path(path).write_text(render_page(tl), encoding="utf-8")


CSS = """
*{box-sizing:border-box}body{margin:0;font:13px/1.35 system-ui,sans-serif;color:#1d2330;background:#f4f5f7;
height:100vh;display:flex;flex-direction:column}
header{padding:6px 10px;background:#1d2330;color:#eef}header .muted{color:#aab}
.controls{display:flex;gap:10px;align-items:center;margin-top:4px}
.slider{flex:1;display:flex;flex-direction:column}#time{width:100%;margin:0}
#ticks{width:100%;height:8px;display:block}.tick{stroke-width:2;vector-effect:non-scaling-stroke}
.k-event{stroke:#f5a623}.k-loss{stroke:#ff4d4f}.k-report{stroke:#4cc3ff}
button,select{font:inherit}#play{min-width:86px}#clock{font-variant-numeric:tabular-nums;min-width:100px}
main{flex:1;display:flex;min-height:0}
#mapwrap{flex:1;position:relative;min-width:0;background:#fff;border-right:1px solid #ccd}
#map{width:100%;height:100%;display:block;cursor:grab;user-select:none}
aside{width:370px;overflow-y:auto;padding:4px 10px}
h2{font-size:13px;margin:10px 0 4px;border-bottom:1px solid #ccd}
.muted{color:#778;font-weight:normal}
table{border-collapse:collapse;width:100%}td,th{padding:1px 4px;text-align:left;vertical-align:top}
th{font-weight:600;color:#556}tr.sel{background:#fff3c4}tr[data-row]{cursor:pointer}
td.act{max-width:120px}td.st{max-width:110px;font-size:12px}
.score{font-size:15px}#reward,#found{font-weight:700;font-variant-numeric:tabular-nums}
#events,#history{margin:0;padding-left:22px;max-height:220px;overflow-y:auto;font-size:12px}
#history li{cursor:pointer}#history li.future{color:#99a}#history li.now{background:#fff3c4}
#events li.k-loss{color:#b42318}#events li.k-report{color:#0b6aa2}
.sw{display:inline-block;width:14px;height:14px;vertical-align:middle;margin-right:5px;border-radius:2px;
color:#fff;font-size:10px;text-align:center;line-height:14px;font-weight:700}
.sw.round{border-radius:50%}.sw.halo{background:#cfe8ff;border:1px solid #69b4ff;border-radius:50%}
.sw.link{height:3px;background:#0ea5e9}.sw.cross{color:#111}.sw.lv1{background:#7f8c99}.sw.lv2{background:#2f3b48}
.legend{list-style:none;padding:0;margin:2px 0;columns:2}
#banner{position:absolute;top:8px;left:50%;transform:translateX(-50%);background:#1d2330e6;color:#fff;
padding:6px 12px;border-radius:6px;font-size:14px;max-width:80%;pointer-events:none}
#outage{position:absolute;bottom:28px;left:8px;background:#b42318;color:#fff;padding:4px 8px;border-radius:4px}
.hint{position:absolute;bottom:4px;right:8px;color:#889;font-size:11px}
.passage{stroke:#b8bec6;stroke-width:calc(var(--u)*0.45);stroke-linecap:round}
.hz-stairs{stroke:#e67e22}.hz-rubble{stroke:#8d5524}.hz-shaft{stroke:#8e44ad}.hz-passage{stroke:#c0392b}
.hz-slope{stroke:#7d8b1a}.passage[class*=hz-]{stroke-width:calc(var(--u)*0.7)}
.passage.collapsed{stroke:#444;stroke-dasharray:calc(var(--u)*0.6);opacity:.6}
.collapse-x{stroke:#111;stroke-width:calc(var(--u)*0.5);display:none}.collapse-x.on{display:inline}
.relay{fill:#0ea5e9;stroke:#fff;stroke-width:calc(var(--u)*0.2);display:none}.relay.on{display:inline}
.sw.relay{color:#0ea5e9;border:none}
#map text{font-size:calc(var(--u)*1.2px)}
#map .hglyph{fill:#fff;font-size:calc(var(--u)*1.3px);font-weight:700;text-anchor:middle}
.sector{fill:#fff;stroke-width:calc(var(--u)*0.3)}
.sector.t-tunnel{stroke:#9aa5b1}.sector.t-urban{stroke:#b7a58f}.sector.t-cave{stroke:#a3967a}
.sector.lv1{fill:#7f8c99}.sector.lv2{fill:#2f3b48}
.halo{fill:#cfe8ff;stroke:#69b4ff;stroke-width:calc(var(--u)*0.15);display:none}.halo.on{display:inline}
#map.outage .halo.on{fill:#ffe2d6;stroke:#f08c62}
.slabel,.rlabel,.blabel{paint-order:stroke;stroke:#fff;stroke-width:calc(var(--u)*0.35)}
#base path{fill:#1d2330}.blabel{text-anchor:middle;font-weight:700}
.link{stroke:#0ea5e9;stroke-width:calc(var(--u)*0.45);stroke-dasharray:calc(var(--u)*1) calc(var(--u)*0.6);display:none}
.link.on{display:inline}
.robot{cursor:pointer}.robot .body{fill:var(--c);stroke:#fff;stroke-width:calc(var(--u)*0.3)}
.robot .rotor{fill:none;stroke:#fff;stroke-width:calc(var(--u)*0.25)}
.robot .ring{fill:none;stroke:#f5b400;stroke-width:calc(var(--u)*0.5);display:none}.robot.sel .ring{display:inline}
.robot .cross{stroke:#111;stroke-width:calc(var(--u)*0.6);display:none}
.robot.lost .cross{display:inline;stroke:#d10000}.robot.immobile .cross,.robot.docked .cross{display:inline}
.robot.lost .body,.robot.immobile .body{opacity:.45}.robot.pending{opacity:.35}.robot.blind .body{fill-opacity:.55}
.rlabel{font-weight:700;fill:var(--c)}.rglyph{fill:#333}
"""

JS = r"""
(function () {
"use strict";
const D = JSON.parse(document.getElementById("replay-data").textContent);
const $ = (id) => document.getElementById(id);
const svg = $("map"), slider = $("time"), clock = $("clock"), playBtn = $("play");
const speedSel = $("speed"), rewardEl = $("reward"), foundEl = $("found");
const banner = $("banner"), outageEl = $("outage"), eventsEl = $("events");
const supG = $("sup-guiding"), supQ = $("sup-queue"), histEl = $("history"), histTitle = $("hist-title");
const dur = D.duration;
const bannerDur = Math.max(20, dur / 40), linkDur = Math.max(15, dur / 60);

function last(arr, t) { // index of the last item whose [0] <= t, or -1
  let lo = 0, hi = arr.length - 1, k = -1;
  while (lo <= hi) { const m = (lo + hi) >> 1; if (arr[m][0] <= t) { k = m; lo = m + 1; } else hi = m - 1; }
  return k;
}
function fmt(t) { t = Math.round(t); const s = t % 60; return Math.floor(t / 60) + ":" + (s < 10 ? "0" : "") + s; }
function setText(el, text) { if (el.textContent !== text) el.textContent = text; }
function setCls(el, name, on) { if (el.classList.contains(name) !== on) el.classList.toggle(name, on); }

const markers = {};
document.querySelectorAll("#robots [data-robot]").forEach((el) => { markers[el.getAttribute("data-robot")] = el; });
const rows = {};
document.querySelectorAll("#team tr[data-row]").forEach((el) => { rows[el.getAttribute("data-row")] = el; });
const halos = Array.from(document.querySelectorAll("#halos .halo"));
const sectorEls = Array.from(document.querySelectorAll("#sectors .sector"));
const passageEls = Array.from(document.querySelectorAll("#passages .passage"));
const crossEls = {};
document.querySelectorAll(".collapse-x").forEach((el) => { crossEls[el.getAttribute("data-p")] = el; });
const linkEls = Array.from(document.querySelectorAll("#links .link"));
const links = D.links.map((l, j) => ({ t: l[0], el: linkEls[j], on: false }));

const robots = D.robots.map((r) => ({
  d: r, el: markers[r.id], row: rows[r.id], glyph: markers[r.id].querySelector(".rglyph"),
  act: rows[r.id].querySelector(".act"), st: rows[r.id].querySelector(".st"), fd: rows[r.id].querySelector(".fd"),
  code: "", label: null,
}));
const byId = {};
robots.forEach((r) => { byId[r.d.id] = r; });

function position(r, t) {
  const segs = r.segs, k = last(segs, t);
  if (k < 0) return [r.start[0], r.start[1], -1];
  const s = segs[k];
  if (t >= s[1] || s[1] <= s[0]) return [s[4], s[5], -1];
  const f = (t - s[0]) / (s[1] - s[0]);
  return [s[2] + f * (s[4] - s[2]), s[3] + f * (s[5] - s[3]), s[6]];
}

function glyphFor(label) {
  if (label.startsWith("search")) return "◎ search";
  if (label.includes("awaiting")) return "… " + label.split(":")[0];
  if (label.startsWith("guided")) return "◆ " + label;
  if (label.startsWith("frontier")) return "→ " + label.slice(11);
  if (label.startsWith("stay")) return "‖ hold";
  if (label.startsWith("queued")) return "… queued";
  return "";
}
// robots in one spot are drawn stacked in a column (data-x/data-y keep the true position)
const unit = Number(svg.getAttribute("data-u")), bin = 1.5 * unit, rowH = 3.0 * unit;
function spread(pos) {
  const groups = new Map(), off = pos.map(() => [0, 0]);
  pos.forEach((p, i) => {
    const key = Math.round(p[0] / bin) + "," + Math.round(p[1] / bin);
    if (!groups.has(key)) groups.set(key, []);
    groups.get(key).push(i);
  });
  groups.forEach((g) => {
    if (g.length < 2) return;
    g.forEach((i, j) => { off[i] = [0, ((g.length - 1) / 2 - j) * rowH]; });
  });
  return off;
}

// step tracks: things that change at instants; replayed from the start on a backward seek
const tracks = [];
function track(items, apply, reset) { const tr = { items, apply, reset, k: -1 }; tracks.push(tr); return tr; }
track(D.explore, (e) => { const el = sectorEls[e[1]]; el.classList.remove("lv1", "lv2"); el.classList.add("lv" + e[2]); },
  () => sectorEls.forEach((el) => el.classList.remove("lv1", "lv2")));
let radioSet = -1;
function showRadio(c) {
  if (c === radioSet) return; radioSet = c;
  const on = new Set(D.radio.sets[c]);
  halos.forEach((el, i) => setCls(el, "on", on.has(i)));
}
track(D.radio.changes, (e) => showRadio(e[1]), () => showRadio(0));
track(D.collapses, (e) => { passageEls[e[1]].classList.add("collapsed"); const x = crossEls[e[1]]; if (x) x.classList.add("on"); },
  () => { passageEls.forEach((el) => el.classList.remove("collapsed")); Object.values(crossEls).forEach((x) => x.classList.remove("on")); });
const relayEls = Array.from(document.querySelectorAll("#relays .relay"));
track(D.relays || [], (e) => relayEls[D.relays.indexOf(e)].classList.add("on"),
  () => relayEls.forEach((el) => el.classList.remove("on")));
track(D.reports, (e) => { rewardEl.textContent = String(e[1]); }, () => { rewardEl.textContent = "0"; });
track(D.events, (e) => {
  const li = document.createElement("li");
  li.className = "k-" + e[1]; li.textContent = fmt(e[0]) + "  " + e[2];
  li.addEventListener("click", () => setTime(e[0]));
  eventsEl.insertBefore(li, eventsEl.firstChild);
}, () => { eventsEl.textContent = ""; });

let cur = -1, selected = null, histK = -2, lastSup = "", lastBanner = -2;

function supervisorAt(t) {
  const g = D.supervisor.guiding.filter((iv) => iv[0] <= t && t < iv[1]);
  const q = D.supervisor.queued.filter((iv) => iv[0] <= t && t < iv[1]);
  return [g, q];
}

function setTime(t) {
  t = Math.min(dur, Math.max(0, Number(t) || 0));
  if (t < cur) { tracks.forEach((tr) => { tr.reset(); tr.k = -1; }); }
  cur = t;
  for (const tr of tracks) {
    while (tr.k + 1 < tr.items.length && tr.items[tr.k + 1][0] <= t) { tr.k += 1; tr.apply(tr.items[tr.k]); }
  }
  const [guiding, queued] = supervisorAt(t);
  const waiting = new Set(queued.map((iv) => iv[2]));
  let found = 0;
  const pos = robots.map((r) => position(r.d, t)), off = spread(pos);
  robots.forEach((r, i) => {
    const d = r.d, p = pos[i];
    r.el.setAttribute("data-x", p[0].toFixed(3)); r.el.setAttribute("data-y", p[1].toFixed(3));
    r.el.setAttribute("transform", "translate(" + (p[0] + off[i][0]).toFixed(3) + " " + (-p[1] - off[i][1]).toFixed(3) + ")");
    const s = d.status[last(d.status, t)];
    let label = p[2] >= 0 ? d.acts[p[2]] : (waiting.has(d.id) ? "queued for the supervisor" : "");
    const blind = d.blind !== null && t >= d.blind;
    const code = s[1] + (blind ? "+blind" : "");
    if (code !== r.code) {
      r.code = code;
      ["pending", "lost", "immobile", "docked"].forEach((c) => setCls(r.el, c, s[1] === c));
      setCls(r.el, "blind", blind);
      setText(r.st, s[2] + (blind ? "; sensors failed" : ""));
    }
    if (label !== r.label) { r.label = label; setText(r.act, label); setText(r.glyph, glyphFor(label)); }
    const f = d.found[last(d.found, t)];
    found += f[1];
    setText(r.fd, f[2] ? f[1] + " (" + f[2] + ")" : String(f[1]));
  });
  setText(foundEl, String(found));
  for (const l of links) { const on = l.t <= t && t < l.t + linkDur; if (on !== l.on) { l.on = on; setCls(l.el, "on", on); } }
  const sup = guiding.map((iv) => iv[2] + (iv[3] ? " → " + iv[3] : "") + " (since " + fmt(iv[0]) + ")").join(", ") || "nobody";
  const que = queued.map((iv) => iv[2] + " (since " + fmt(iv[0]) + ")").join(", ") || "nobody";
  if (sup + que !== lastSup) { lastSup = sup + que; setText(supG, sup); setText(supQ, que); }
  const ev = D.events, k = last(ev, t);
  let b = k;
  while (b >= 0 && ev[b][1] === "report") b -= 1;
  b = b >= 0 && t < ev[b][0] + bannerDur ? b : -1;
  if (b !== lastBanner) { lastBanner = b; banner.hidden = b < 0; if (b >= 0) banner.textContent = fmt(ev[b][0]) + "  " + ev[b][2]; }
  const o = D.radio.outages.find((iv) => iv[0] <= t && t < iv[1]);
  outageEl.hidden = !o; if (o) setText(outageEl, "⚠ " + o[2]);
  setCls(svg, "outage", !!o);
  if (selected) markHistory(t);
  if (Math.abs(Number(slider.value) - t) > 0.05) slider.value = String(t);
  setText(clock, fmt(t) + " / " + fmt(dur));
}

function markHistory(t) {
  const h = selected.d.history, k = last(h, t);
  if (k === histK) return;
  histK = k;
  Array.from(histEl.children).forEach((li, i) => { setCls(li, "future", i > k); setCls(li, "now", i === k); });
}

function select(id) {
  if (selected) { selected.el.classList.remove("sel"); selected.row.classList.remove("sel"); }
  selected = byId[id]; selected.el.classList.add("sel"); selected.row.classList.add("sel");
  histTitle.textContent = "History of " + id + " (" + selected.d.type + ")";
  histEl.textContent = "";
  selected.d.history.forEach((e) => {
    const li = document.createElement("li");
    li.textContent = fmt(e[0]) + "  " + e[1];
    li.title = e[0] + " s"; li.addEventListener("click", () => setTime(e[0]));
    histEl.appendChild(li);
  });
  histK = -2; markHistory(cur);
}

// playback
let playing = false, lastTs = null;
function frame(ts) {
  if (!playing) return;
  if (lastTs !== null) {
    setTime(cur + (ts - lastTs) / 1000 * Number(speedSel.value));
    if (cur >= dur) { pause(); return; }
  }
  lastTs = ts;
  requestAnimationFrame(frame);
}
function play() { if (cur >= dur) setTime(0); playing = true; lastTs = null; playBtn.textContent = "❚❚ pause"; requestAnimationFrame(frame); }
function pause() { playing = false; playBtn.textContent = "▶ play"; }
playBtn.addEventListener("click", () => (playing ? pause() : play()));
slider.addEventListener("input", () => setTime(slider.value));
document.addEventListener("keydown", (e) => {
  if (e.target.tagName === "SELECT" || e.target.tagName === "INPUT") return;
  if (e.key === " ") { e.preventDefault(); playing ? pause() : play(); }
  if (e.key === "ArrowRight") setTime(cur + dur / 100);
  if (e.key === "ArrowLeft") setTime(cur - dur / 100);
});

// zoom and pan
const vb0 = svg.getAttribute("data-viewbox").split(" ").map(Number);
let vb = vb0.slice(), drag = null, moved = false;
function applyVb() { svg.setAttribute("viewBox", vb.map((v) => v.toFixed(3)).join(" ")); }
function toMap(ev) {
  const pt = svg.createSVGPoint(); pt.x = ev.clientX; pt.y = ev.clientY;
  return pt.matrixTransform(svg.getScreenCTM().inverse());
}
svg.addEventListener("wheel", (ev) => {
  ev.preventDefault();
  const p = toMap(ev), f = ev.deltaY > 0 ? 1.2 : 1 / 1.2;
  vb = [p.x - (p.x - vb[0]) * f, p.y - (p.y - vb[1]) * f, vb[2] * f, vb[3] * f]; applyVb();
}, { passive: false });
svg.addEventListener("pointerdown", (ev) => { drag = toMap(ev); moved = false; });
svg.addEventListener("pointermove", (ev) => {
  if (!drag) return;
  const p = toMap(ev), dx = p.x - drag.x, dy = p.y - drag.y;
  if (Math.abs(dx) + Math.abs(dy) > vb[2] / 300) { moved = true; vb[0] -= dx; vb[1] -= dy; applyVb(); }
});
window.addEventListener("pointerup", () => { drag = null; });
svg.addEventListener("dblclick", () => { vb = vb0.slice(); applyVb(); });
robots.forEach((r) => {
  r.el.addEventListener("click", (ev) => { if (!moved) select(r.d.id); ev.stopPropagation(); });
  r.row.addEventListener("click", () => select(r.d.id));
});

setTime(0);
window.ctafReplay = { setTime, time: () => cur, play, pause, duration: dur, ready: true };
})();
"""
