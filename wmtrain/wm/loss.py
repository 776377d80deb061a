"""The WM training objective: L_total = L_BCE + λ · L_smooth (paper, "WM Network Training")."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def smoothness_loss(w: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_smooth = (1/K) Σ_i Σ_t (w_{t,i} − w_{t−1,i})², per training sequence; mean over the batch.

    ``w`` (B, T, K) relaxation levels; ``mask`` (B, T) bool marks real (non-padding) timesteps: a
    difference counts only when both of its timesteps are real. Returns a scalar.
    """
    d2 = (w[:, 1:] - w[:, :-1]).pow(2).sum(dim=-1) / w.shape[-1]  # (B, T-1): (1/K) Σ_i (Δw)²
    if mask is not None:
        pair = (mask[:, 1:] & mask[:, :-1]).to(d2.dtype)
        d2 = d2 * pair
    return d2.sum(dim=1).mean()


def bce_loss(logits: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_BCE: binary cross-entropy of σ(logits) against ``target`` in [0, 1], mean over real
    timesteps and joints (computed from logits for numerical stability)."""
    bce = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    if mask is None:
        return bce.mean()
    m = mask.unsqueeze(-1).to(bce.dtype)
    return (bce * m).sum() / (m.sum() * bce.shape[-1]).clamp_min(1.0)


def total_loss(
    logits: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None, smoothness_weight: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """L_total = L_BCE + λ · L_smooth; returns the loss tensor and its parts as floats."""
    bce = bce_loss(logits, target, mask)
    smooth = smoothness_loss(torch.sigmoid(logits), mask)
    loss = bce + smoothness_weight * smooth
    return loss, {"loss": float(loss.detach()), "bce": float(bce.detach()), "smoothness": float(smooth.detach())}
