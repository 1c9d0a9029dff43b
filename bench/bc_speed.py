"""bench_bc's speed section (pure torch): training throughput against the cores' limit, and the
library options tried on the training step (channels-last, bf16 autocast, torch.compile).

``train_flops_per_sample``: FLOPs of one forward + backward pass per sample, counted by
``torch.utils.flop_counter.FlopCounterMode`` (convolutions and matrix products; element-wise
work is not counted, so the fraction is an upper bound on the useful share).
``peak_flops``: cores x clock x FLOPs per cycle of the vector units: 32 fp32 FLOPs per cycle
and core with AVX2 + FMA (two 8-lane fused multiply-adds), 64 with AVX-512, 16 with AVX only.
``try_options``: each option's samples/s on the same in-memory step as the plain step, and the
largest relative difference of its first-step outputs and gradients to the plain step's;
kept only if faster and within ``TOLERANCE`` (compared in eval mode: dropout off).
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

TOLERANCE = 1e-3
"""Largest relative difference (outputs, gradients; max |a-b| / max |a|) an option may show."""


def cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    line = next((ln for ln in text.splitlines() if ln.startswith("flags")), "")
    return set(line.split(":", 1)[-1].split())


def cpu_ghz() -> float:
    """The current clock of core 0 from /proc/cpuinfo (GHz), 0 when unknown."""
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.startswith("cpu MHz"):
                return float(ln.split(":")[1]) / 1000.0
    except (OSError, ValueError):
        pass
    return 0.0


def flops_per_cycle(flags: set[str]) -> int:
    if "avx512f" in flags:
        return 64
    if "avx2" in flags and "fma" in flags:
        return 32
    return 16 if "avx" in flags else 8


def peak_flops(cores: int) -> tuple[float, str]:
    flags = cpu_flags()
    ghz, per = cpu_ghz(), flops_per_cycle(flags)
    return cores * ghz * 1e9 * per, f"{cores} cores x {ghz:.2f} GHz x {per} fp32 FLOPs/cycle"


def train_flops_per_sample(model: torch.nn.Module, loss_fn: torch.nn.Module, x: torch.Tensor, y: torch.Tensor) -> float:
    m = copy.deepcopy(model).train()
    counter = FlopCounterMode(display=False)
    with counter:
        loss_fn(m(x), y).backward()
    return counter.get_total_flops() / x.shape[0]


@dataclass
class Option:
    name: str
    samples_per_s: float
    max_rel_diff: float
    available: bool = True
    note: str = ""


def _rel(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a.float() - b.float()).abs().max() / a.float().abs().max().clamp_min(1e-12))


def _first_step(model: torch.nn.Module, loss_fn: torch.nn.Module, x: torch.Tensor, y: torch.Tensor, prep: Callable):
    # eval mode: dropout masks follow the memory layout, so train-mode outputs of a
    # channels-last copy differ by the masks alone; batch norm uses its running statistics
    m = copy.deepcopy(model).eval()
    fn, xx = prep(m, x)
    out = fn(xx)
    loss_fn(out.float(), y).backward()
    grads = torch.cat([p.grad.reshape(-1) for p in m.parameters() if p.grad is not None])
    return out.detach().float(), grads


def _speed(model, loss_fn, x, y, prep: Callable, steps: int) -> float:
    m = copy.deepcopy(model).train()
    opt = torch.optim.Adam(m.parameters(), lr=1e-3)
    fn, xx = prep(m, x)
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        loss_fn(fn(xx).float(), y).backward()
        opt.step()
        if i:  # the first step warms up (and compiles)
            times.append(time.perf_counter() - t0)
    times.sort()
    return x.shape[0] / times[len(times) // 2]


def try_options(model: torch.nn.Module, loss_fn: torch.nn.Module, x: torch.Tensor, y: torch.Tensor, steps: int):
    """The plain step and each option: ``[Option]``, plain first."""
    flags = cpu_flags()

    def plain(m, xx):
        return m, xx

    def channels_last(m, xx):
        m.to(memory_format=torch.channels_last)
        return m, xx.contiguous(memory_format=torch.channels_last)

    def bf16(m, xx):
        def fn(inp):
            with torch.autocast("cpu", dtype=torch.bfloat16):
                return m(inp)

        return fn, xx

    def compiled(m, xx):
        return torch.compile(m), xx

    options: list[tuple[str, Callable, bool, str]] = [
        ("plain (fp32, contiguous)", plain, True, ""),
        ("channels-last", channels_last, True, ""),
        (
            "bf16 autocast",
            bf16,
            bool({"avx512_bf16", "amx_bf16"} & flags),
            "the CPU has neither avx512_bf16 nor amx_bf16: emulated bf16 is slower, not tried",
        ),
        ("torch.compile", compiled, True, ""),
    ]
    ref_out, ref_grad = _first_step(model, loss_fn, x, y, plain)
    results = []
    for name, prep, available, note in options:
        if not available:
            results.append(Option(name, float("nan"), float("nan"), False, note))
            continue
        try:
            out, grad = _first_step(model, loss_fn, x, y, prep)
            diff = max(_rel(ref_out, out), _rel(ref_grad, grad))
            results.append(Option(name, _speed(model, loss_fn, x, y, prep, steps), diff))
        except Exception as err:  # noqa: BLE001 - an option that does not work here is reported
            results.append(
                Option(name, float("nan"), float("nan"), False, f"failed: {type(err).__name__}: {err}"[:160])
            )
    return results
