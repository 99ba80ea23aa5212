"""Fast search for a recipe that learns the image-only control (issue 18), on one CPU thread.

The same model (a Qwen2.5-VL built from a :class:`~compassnav.train.presets.ModelSize`),
the same control images (:func:`compassnav.train.control.control_sample`), the same chat
template and processor as ``compassnav train control``, but a plain AdamW loop on the
answer digit alone, with every image preprocessed once: the TRL path re-collates every
batch, which on two shared cores made a run of 300 steps cost 10 minutes. The recipe found
here is then confirmed through ``compassnav train control`` (the real SFT path).

Held-out accuracy is the argmax of the answer digit (teacher forcing ``<answer>``, as
:func:`compassnav.train.probes.answer_accuracy`); "black" is the largest change of the
digit probabilities when the image is replaced by a black one. One JSON line per
evaluation goes to ``--log``.

    PYTHONPATH=src python benchmarks/learn_control.py --preset small --layout shuffled \\
        --set max_image_tokens=48 --min-discs 1 --steps 400 --log runs-learn/x.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path


def _encode(processor, samples, black: bool = False):
    """Stacked model inputs of ``samples`` (one prompt, one image size: equal lengths)."""
    import torch
    from PIL import Image

    from compassnav.prompts.answers import OPEN
    from compassnav.train.datasets import _pil, prompt_messages

    ids, pix, grids = [], [], []
    for s in samples:
        text = processor.apply_chat_template(prompt_messages(s), tokenize=False, add_generation_prompt=True) + OPEN
        img = _pil(s.image)
        if black:
            img = Image.new("RGB", img.size)
        b = processor(text=[text], images=[img], return_tensors="pt")
        ids.append(b["input_ids"][0])
        pix.append(b["pixel_values"].to(torch.float16))
        grids.append(b["image_grid_thw"][0])
    return torch.stack(ids), pix, torch.stack(grids)


def _forward(model, enc, idx):
    import torch

    ids, pix, grids = enc
    sel = ids[idx]
    return model(input_ids=sel, attention_mask=torch.ones_like(sel),
                 pixel_values=torch.cat([pix[i] for i in idx]).float(), image_grid_thw=grids[idx]).logits[:, -1]


def _digit_probs(model, enc, digits, batch=16):
    import torch

    out = []
    with torch.no_grad():
        for i in range(0, len(enc[0]), batch):
            idx = list(range(i, min(i + batch, len(enc[0]))))
            out.append(torch.softmax(_forward(model, enc, idx).float(), -1)[:, digits])
    return torch.cat(out)


def main() -> None:
    import torch

    from compassnav.train.control import HELDOUT_SEED_OFFSET, ControlData, control_sample
    from compassnav.train.presets import preset
    from compassnav.train.tiny import build_tiny_model

    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="small")
    ap.add_argument("--set", action="append", default=[], help="ModelSize field=value")
    ap.add_argument("--data", action="append", default=[], help="ControlData field=value (train set)")
    ap.add_argument("--layout", default="shuffled")
    ap.add_argument("--min-discs", type=int, default=None, help="train images draw min..positions discs")
    ap.add_argument("--max-discs", type=int, default=None, help="train images draw at most this many discs")
    ap.add_argument("--curriculum-steps", type=int, default=0,
                    help="train on the min-discs set for these steps, then on the full set")
    ap.add_argument("--stage", action="append", default=[],
                    help="STEPS:JSON -- train STEPS steps on images drawn with these ControlData overrides "
                    "(a JSON list: an equal mixture); the stages run in order before the main train set")
    ap.add_argument("--train", type=int, default=512)
    ap.add_argument("--heldout", type=int, default=128)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--wd", type=float, default=0.0)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--schedule", default="cosine", choices=["cosine", "constant"])
    ap.add_argument("--eval-every", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log", required=True)
    ap.add_argument("--minutes", type=float, default=10.0, help="stop (and evaluate) after this wall time")
    a = ap.parse_args()
    torch.set_num_threads(1)

    def typed(model_cls, pairs):
        fields = model_cls.model_fields
        out = {}
        for p in pairs:
            k, v = p.split("=", 1)
            ann = fields[k].annotation
            out[k] = v if ann is str else (None if v == "null" else json.loads(v))
        return out

    size = preset(a.preset).model_copy(update=typed(type(preset(a.preset)), a.set))
    size = type(size).model_validate(size.model_dump())
    log = Path(a.log)
    log.parent.mkdir(parents=True, exist_ok=True)
    mdir = build_tiny_model(log.with_suffix(".model"), a.seed, size)
    from compassnav.models.checkpoint import load_model

    model, processor = load_model(mdir)
    params = sum(p.numel() for p in model.parameters())
    base = dict(layout=a.layout, **typed(ControlData, a.data))
    full = ControlData(**base)
    cur = ControlData(**base, min_discs=a.min_discs, max_discs=a.max_discs) if a.min_discs or a.max_discs else full
    t0 = time.perf_counter()
    tr_cur = [control_sample(i, a.seed, cur) for i in range(a.train)]
    held = [control_sample(i, a.seed + HELDOUT_SEED_OFFSET, full) for i in range(a.heldout)]
    enc_cur, enc_held = _encode(processor, tr_cur), _encode(processor, held)
    held_cur = [control_sample(i, a.seed + HELDOUT_SEED_OFFSET, cur) for i in range(a.heldout)] if cur is not full else []
    enc_held_cur = _encode(processor, held_cur) if held_cur else None
    enc_full = enc_cur
    if a.curriculum_steps and cur is not full:
        enc_full = _encode(processor, [control_sample(i, a.seed, full) for i in range(a.train)])
    tok = processor.tokenizer
    digits = [tok.encode(str(k), add_special_tokens=False)[0] for k in range(full.positions + 1)]
    y_cur = torch.tensor([digits[s.optimal_id] for s in tr_cur])
    y_full = torch.tensor([digits[control_sample(i, a.seed, full).optimal_id] for i in range(a.train)]) \
        if enc_full is not enc_cur else y_cur
    held_y = torch.tensor([s.optimal_id for s in held])
    stages = []  # (steps, encoded inputs, targets)
    for k, spec in enumerate(a.stage):
        n_steps, js = spec.split(":", 1)
        mix = json.loads(js)
        mix = mix if isinstance(mix, list) else [mix]
        ss = [control_sample(i, a.seed + 1000 * (k + 1), ControlData(**{**base, **mix[i % len(mix)]}))
              for i in range(a.train)]
        hs = [control_sample(i, a.seed + HELDOUT_SEED_OFFSET + 1000 * (k + 1),
                             ControlData(**{**base, **mix[i % len(mix)]})) for i in range(64)]
        stages.append((int(n_steps), _encode(processor, ss), torch.tensor([digits[s.optimal_id] for s in ss]),
                       _encode(processor, hs), torch.tensor([s.optimal_id for s in hs])))
    n_img = int((enc_held[0][0] == model.config.image_token_id).sum())
    prep = time.perf_counter() - t0
    common = max(set(y_full.tolist()), key=y_full.tolist().count)  # the best image-blind answer
    blind = float((held_y == digits.index(common)).float().mean())
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=a.wd)

    def lr_at(step):
        if step < a.warmup:
            return (step + 1) / a.warmup
        if a.schedule == "constant":
            return 1.0
        return 0.5 * (1 + math.cos(math.pi * (step - a.warmup) / max(1, a.steps - a.warmup)))

    sched = torch.optim.lr_scheduler.LambdaLR(opt, lr_at)
    g = torch.Generator().manual_seed(a.seed)
    head = dict(preset=a.preset, size=a.set, data=a.data, layout=a.layout, min_discs=a.min_discs, max_discs=a.max_discs,
                curriculum_steps=a.curriculum_steps, stages=a.stage, train=a.train, batch=a.batch, lr=a.lr, wd=a.wd,
                warmup=a.warmup, schedule=a.schedule, params=params, image_tokens=n_img, blind_acc=blind, prep_s=round(prep, 1))
    with log.open("w") as f:
        f.write(json.dumps(head) + "\n")

    def evaluate(step, loss_ema, wall, final=False):
        model.eval()
        p = _digit_probs(model, enc_held, digits)
        acc = float((p[:, 1:].argmax(1) + 1 == held_y).float().mean())
        hloss = float(-(p[torch.arange(len(held_y)), held_y].clamp_min(1e-30).log()).mean())
        rec = dict(step=step, wall_s=round(wall, 1), train_loss=round(loss_ema, 4), heldout_acc=acc,
                   heldout_loss=round(hloss, 4))
        if enc_held_cur is not None:  # held-out images drawn like the curriculum's
            pc = _digit_probs(model, enc_held_cur, digits)
            rec["heldout_cur_acc"] = float((pc[:, 1:].argmax(1) + 1 == torch.tensor([s.optimal_id for s in held_cur]))
                                           .float().mean())
        done = 0
        for j, (n_steps, _, _, h_enc, h_y) in enumerate(stages):  # the stage trained now, on its own held-out
            if step <= done + n_steps:
                ps = _digit_probs(model, h_enc, digits)
                rec[f"stage{j}_heldout_acc"] = float((ps[:, 1:].argmax(1) + 1 == h_y).float().mean())
                break
            done += n_steps
        if final:
            k = min(32, len(held))
            sub = (enc_held[0][:k], enc_held[1][:k], enc_held[2][:k])
            dark = _encode(processor, held[:k], black=True)
            pr, pd = _digit_probs(model, sub, digits), _digit_probs(model, dark, digits)
            rec["black_max_change"] = round(float((pr - pd).abs().max()), 4)
            rec["black_argmax_changed"] = float((pr.argmax(1) != pd.argmax(1)).float().mean())
            rec["final"] = True
        with log.open("a") as f:
            f.write(json.dumps(rec) + "\n")
        model.train()
        return rec

    model.train()
    loss_ema, t_train, step = math.log(full.positions), time.perf_counter(), 0
    for step in range(a.steps):
        enc, y = (enc_cur, y_cur) if step < a.curriculum_steps or not a.curriculum_steps else (enc_full, y_full)
        done = 0
        for n_steps, s_enc, s_y, _, _ in stages:
            if step < done + n_steps:
                enc, y = s_enc, s_y
                break
            done += n_steps
        idx = torch.randint(0, a.train, (a.batch,), generator=g).tolist()
        loss = torch.nn.functional.cross_entropy(_forward(model, enc, idx).float(), y[idx])
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        sched.step()
        loss_ema = 0.9 * loss_ema + 0.1 * float(loss.detach())
        wall = time.perf_counter() - t_train
        if (step + 1) % a.eval_every == 0 and step + 1 < a.steps:
            evaluate(step + 1, loss_ema, wall)
        if wall > a.minutes * 60:
            break
    print(json.dumps(evaluate(step + 1, loss_ema, time.perf_counter() - t_train, final=True)))


if __name__ == "__main__":
    main()
