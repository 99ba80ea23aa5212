"""``compassnav eval report RUN_DIR`` -> ``RUN_DIR/report/index.html``: one self-contained page.

Everything is inside the file (images as data URIs, charts as inline SVG, a few lines of
plain JavaScript, no network): the results table in the paper's layout, per-category SR /
SPL bars, the outcome breakdown, a gallery of trajectory maps and episode GIFs, and a step
viewer (annotated frame, prompt, response, chosen action, Stop Agent answer) per episode.
The page holds at most ``max_episodes`` episodes (the first ones, in episode order) and
says so when the run has more (``eval report --max-episodes N``); the episode cards can be
filtered by outcome and sorted, and the step viewer names STOP, the default move and escapes
as such and lists every candidate with its ground-truth distance to the goal. An
attribution section credits the catalog models the run's houses showed.
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path
from typing import Any

from PIL import Image

from compassnav.decision.choice import CHOICE_NAMES
from compassnav.eval.results import scoring_label
from compassnav.eval.run import RESULTS_FILE, TABLE_FILE
from compassnav.eval.store import EPISODES_FILE, read_episode_lines
from compassnav.sim.assets.credits import ATTRIBUTION_KEY

REPORT_DIR = "report"
MAX_EPISODES = 48
THUMB_WIDTH = 400  # step-viewer frames: small enough that a 48-episode page stays a few tens of MB
THUMB_QUALITY = 80
MAP_THUMB_WIDTH = 300
BAR_W, BAR_H, BAR_GAP = 28, 160, 14
COLORS = {"sr": "#2a9d8f", "spl": "#e9c46a", "success": "#2a9d8f", "false_positive_stop": "#e76f51",
          "budget_exhausted": "#f4a261", "decision_cap": "#8d99ae", "gave_up": "#6c757d"}

CSS = """body{font-family:system-ui,sans-serif;margin:24px;color:#222;max-width:1200px}
table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ccc;padding:4px 10px;text-align:right}
th:first-child,td:first-child{text-align:left}.cards{display:flex;flex-wrap:wrap;gap:12px}
.card{border:1px solid #ddd;padding:8px;width:340px;word-break:break-all}.card img{width:100%}pre{white-space:pre-wrap;background:#f6f6f6;
padding:6px;max-height:220px;overflow:auto;font-size:12px}#viewer img{max-width:640px;width:100%}"""

JS = """const names=JSON.parse(document.getElementById('choice-names').textContent);
const cards=[...document.querySelectorAll('.card')],box=document.querySelector('.cards');
function arrange(){const o=document.getElementById('outcome').value,k=document.getElementById('sort').value;
cards.sort((a,b)=>k==='index'?a.dataset.index-b.dataset.index:b.dataset[k]-a.dataset[k]);
cards.forEach(c=>{c.style.display=(o===''||c.dataset.outcome===o)?'':'none';box.appendChild(c);});}
document.getElementById('outcome').addEventListener('change',arrange);document.getElementById('sort').addEventListener('change',arrange);
function chosen(id){return id in names?names[id]:'candidate '+id;}
const data=JSON.parse(document.getElementById('steps-data').textContent);
const sel=document.getElementById('ep'),sl=document.getElementById('step');
function show(){const ep=data[sel.value];if(!ep||!ep.steps.length){return;}
sl.max=ep.steps.length-1;const s=ep.steps[Math.min(sl.value,ep.steps.length-1)];
document.getElementById('frame').src=s.frame;const ex=document.getElementById('explored');
if(s.explored){ex.src=s.explored;ex.style.display='';}else{ex.removeAttribute('src');ex.style.display='none';}document.getElementById('info').textContent=
'step '+s.step+' | chosen: '+chosen(s.chosen_id)+' | stop answer: '+
(s.stop?'STOP':'continue')+(s.stop_parsed?'':' (unparsable)')+' | goal distance '+s.goal_distance+' m';
document.getElementById('response').textContent=s.response===null?'(no navigation call: STOP)':s.response;
document.getElementById('stop').textContent=s.stop_response;document.getElementById('prompt').textContent=s.prompt;
const best=Math.min(...(s.candidates||[]).filter(c=>c.distance!==null).map(c=>c.distance));
document.getElementById('cands').innerHTML='<tr><th>id</th><th>r (m)</th><th>theta (rad)</th><th>ground-truth distance (m)</th></tr>'+
(s.candidates||[]).map(c=>'<tr'+(c.id===s.chosen_id?' style="font-weight:bold"':'')+'><td>'+c.id+'</td><td>'+c.r+'</td><td>'+c.theta+
'</td><td>'+(c.distance===null?'unreachable':c.distance+(c.distance===best?' (optimal)':''))+'</td></tr>').join('');}
Object.keys(data).forEach(k=>{const o=document.createElement('option');o.value=k;o.textContent=k;sel.appendChild(o);});
sel.addEventListener('change',()=>{sl.value=0;show();});sl.addEventListener('input',show);show();"""


def _data_uri(path: Path, width: int | None = None) -> str:
    if path.suffix == ".gif" or width is None:
        mime = {".gif": "image/gif", ".png": "image/png", ".jpg": "image/jpeg"}[path.suffix]
        return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode()}"
    img = Image.open(path).convert("RGB")
    if img.width > width:
        img = img.resize((width, round(img.height * width / img.width)))
    buf = io.BytesIO()
    img.save(buf, format="JPEG", quality=THUMB_QUALITY)
    return f"data:image/jpeg;base64,{base64.b64encode(buf.getvalue()).decode()}"


def _thumb(folder: Path, rel: str | None, width: int) -> str:
    """A frame of the step log as a small data URI ("" when the log has none)."""
    return _data_uri(folder / rel, width) if rel and (folder / rel).is_file() else ""


def _bars(per_category: dict[str, Any]) -> str:
    cats = list(per_category)
    w = len(cats) * (2 * BAR_W + BAR_GAP) + BAR_GAP
    parts = [f'<svg width="{w}" height="{BAR_H + 40}" role="img" aria-label="SR and SPL per category">']
    for i, c in enumerate(cats):
        x = BAR_GAP + i * (2 * BAR_W + BAR_GAP)
        for j, key in enumerate(("sr", "spl")):
            h = BAR_H * float(per_category[c][key])
            parts.append(f'<rect x="{x + j * BAR_W}" y="{BAR_H - h:.1f}" width="{BAR_W - 2}" height="{h:.1f}" '
                         f'fill="{COLORS[key]}"><title>{html.escape(c)} {key.upper()} {100 * per_category[c][key]:.1f}%</title></rect>')
        parts.append(f'<text x="{x}" y="{BAR_H + 14}" font-size="10">{html.escape(c[:12])}</text>')
    parts.append(f'<text x="4" y="{BAR_H + 34}" font-size="11" fill="{COLORS["sr"]}">SR</text>'
                 f'<text x="30" y="{BAR_H + 34}" font-size="11" fill="#b08900">SPL</text></svg>')
    return "".join(parts)


def _outcomes(outcomes: dict[str, int]) -> str:
    total = max(1, sum(outcomes.values()))
    rows = "".join(f'<tr><td>{html.escape(k)}</td><td>{v}</td><td><svg width="220" height="12"><rect width="{220 * v / total:.1f}" '
                   f'height="12" fill="{COLORS.get(k, "#999")}"/></svg></td></tr>' for k, v in outcomes.items())
    return f"<table><tr><th>Outcome</th><th>Episodes</th><th></th></tr>{rows}</table>"


def _table(results: dict[str, Any]) -> str:
    def row(name: str, s: dict[str, Any]) -> str:
        return (f"<tr><td>{html.escape(name)}</td><td>{100 * s['sr']:.1f}</td><td>{100 * s['spl']:.1f}</td>"
                f"<td>{100 * s['soft_spl']:.1f}</td><td>{s['decisions']:.1f}</td>"
                f"<td>{s.get('steps', s['primitive_steps']):.1f}</td><td>{100 * s['invalid_rate']:.1f}</td>"
                f"<td>{s['episodes']}</td></tr>")

    head = ("<tr><th></th><th>SR (%)</th><th>SPL (%)</th><th>Soft SPL (%)</th><th>Decisions</th><th>Steps</th>"
            "<th>Invalid (%)</th><th>Episodes</th></tr>")
    body = row("overall", results["overall"]) + "".join(row(c, s) for c, s in results["per_category"].items())
    return f"<table>{head}{body}</table>"


def _episode(run: Path, ep: dict[str, Any]) -> tuple[str, list[dict[str, Any]]]:
    files = ep.get("files", {})
    media = "".join(f'<img alt="{k} of episode {ep["index"]}" src="{_data_uri(run / files[k])}">'
                    for k in ("map", "video") if k in files and (run / files[k]).is_file())
    card = (f'<div class="card" data-index="{ep["index"]}" data-outcome="{html.escape(ep["outcome"])}" '
            f'data-spl="{ep["spl"]}" data-decisions="{ep["decisions"]}"><b>#{ep["index"]} {html.escape(ep["episode_id"])}</b> ({html.escape(ep["category"])})<br>'
            f'{html.escape(ep["outcome"])} - SPL {ep["spl"]:.2f}, {ep["decisions"]} decisions{media}</div>')
    steps = []
    path = run / files.get("steps", "")
    if files.get("steps") and path.is_file():
        folder = path.parent
        for line in path.read_text(encoding="utf-8").splitlines():
            s = json.loads(line)
            steps.append({k: s.get(k) for k in ("step", "chosen_id", "invalid", "stop", "stop_parsed", "goal_distance",
                                                 "response", "stop_response", "prompt", "candidates")}
                         | {"frame": _thumb(folder, s.get("frame_annotated"), THUMB_WIDTH),
                            "explored": _thumb(folder, s.get("frame_explored"), MAP_THUMB_WIDTH)})
    return card, steps


def _attribution(results: dict[str, Any]) -> str:
    """The credits of the catalog models the run's houses showed (``results.json``'s record)."""
    record = results.get(ATTRIBUTION_KEY)
    if not isinstance(record, dict):
        return ("<p>This run did not record the models its houses show (it predates credits): "
                "<code>compassnav eval run --resume</code> with the same options records them.</p>")
    models = record.get("models") or []
    parts = [f"<p>{html.escape(str(record.get('note', '')))}.</p>"]
    if models:
        rows = "".join("<tr>" + "".join(f"<td>{html.escape(str(m.get(k, '')))}</td>"
                                        for k in ("id", "name", "creator", "catalog", "licence")) + "</tr>" for m in models)
        parts.append(f"<table><tr><th>Model</th><th>Name</th><th>Creator</th><th>Catalog</th><th>Licence</th></tr>{rows}</table>")
        parts.append("<ul>" + "".join(f"<li>{html.escape(str(m.get('credit', '')))}</li>" for m in models) + "</ul>")
    return "".join(parts)


def write_report(run_dir: str | Path, max_episodes: int = MAX_EPISODES) -> Path:
    run = Path(run_dir)
    if not (run / RESULTS_FILE).is_file():
        raise ValueError(f"{run} has no {RESULTS_FILE}: run `compassnav eval run --out {run}` first")
    results = json.loads((run / RESULTS_FILE).read_text(encoding="utf-8"))
    if max_episodes < 1:
        raise ValueError(f"max_episodes must be >= 1, got {max_episodes}")
    every, _ = read_episode_lines(run / EPISODES_FILE)
    eps = sorted(every, key=lambda e: e["index"])[:max_episodes]
    shown = (f"all {len(eps)} episodes" if len(eps) == len(every) else
             f"the first {len(eps)} of {len(every)} episodes (<code>compassnav eval report --max-episodes N</code> "
             "shows more)")
    cards, viewer = [], {}
    for ep in eps:
        card, steps = _episode(run, ep)
        cards.append(card)
        viewer[f'#{ep["index"]} {ep["episode_id"]}'] = {"steps": steps}
    cfg = results["config"]
    table_md = (run / TABLE_FILE).read_text(encoding="utf-8") if (run / TABLE_FILE).is_file() else ""
    steps_json = json.dumps(viewer).replace("</", "<\\/")  # no "</script>" inside the data block
    outcome_options = "".join(f'<option value="{html.escape(o)}">{html.escape(o)}</option>'
                              for o in sorted({e["outcome"] for e in eps}))
    page = f"""<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>CompassNav evaluation</title>
<link rel="icon" href="data:,"><style>{CSS}</style></head><body>
<h1>CompassNav evaluation</h1>
<p>Task <b>{html.escape(str(cfg.get("task")))}</b>, split <b>{html.escape(str(cfg.get("split")))}</b>, policy
<code>{html.escape(str(cfg.get("policy")))}</code>, Stop Agent <code>{html.escape(str(cfg.get("stop")))}</code>,
{results["overall"]["episodes"]} episodes, {html.escape(scoring_label(cfg))}.</p>
<h2>Results</h2>{_table(results)}
<details><summary>Markdown table (paper layout)</summary><pre>{html.escape(table_md)}</pre></details>
<h2>Per category</h2>{_bars(results["per_category"])}
<h2>Outcomes</h2>{_outcomes(results["outcomes"])}
<h2>Episodes</h2><p id="shown">This page shows {shown}.</p>
<p>Outcome <select id="outcome"><option value="">all</option>{outcome_options}</select>
sort by <select id="sort"><option value="index">episode</option><option value="spl">SPL</option>
<option value="decisions">decisions</option></select></p><div class="cards">{"".join(cards)}</div>
<h2>Step viewer</h2><div id="viewer"><select id="ep"></select> <input id="step" type="range" min="0" value="0">
<p id="info"></p><img id="frame" alt="annotated frame"> <img id="explored" alt="explored map" style="max-width:300px"><h3>Response</h3><pre id="response"></pre>
<h3>Candidates</h3><table id="cands"></table><h3>Stop Agent</h3><pre id="stop"></pre><details><summary>Prompt</summary><pre id="prompt"></pre></details></div>
<h2 id="attribution">Attribution</h2>{_attribution(results)}
<script type="application/json" id="steps-data">{steps_json}</script>
<script type="application/json" id="choice-names">{json.dumps(CHOICE_NAMES)}</script>
<script>{JS}</script></body></html>"""
    out = run / REPORT_DIR
    out.mkdir(parents=True, exist_ok=True)
    (out / "index.html").write_text(page, encoding="utf-8")
    return out / "index.html"
