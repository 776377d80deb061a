"""The WM network W_θ: stacked LSTM → fully connected → K sigmoid relaxation levels.

Paper table: input 230 per frame (10 frames × K = 23), hidden [256, 256, 64], sigmoid output,
dropout 0.1. Reading (reference README §2): two LSTM layers of 256 units, then a 64-unit fully
connected layer (ELU), then a linear layer to K outputs and a sigmoid; dropout 0.1 between layers.
The split between LSTM and FC layers is ``lstm_layers`` of the config.

The model takes raw joint-angle windows (rad) and normalises them itself with the training split's
per-joint statistics (buffers saved with the weights), so exported models need nothing else.
"""

from __future__ import annotations

import torch
from torch import nn


class WMNet(nn.Module):
    """x (B, T, D = window_frames·K) rad → logits (B, T, K); state (h, c) each (layers, B, H)."""

    def __init__(
        self,
        num_joints: int,
        window_frames: int = 10,
        hidden_sizes=(256, 256, 64),
        lstm_layers: int = 2,
        dropout: float = 0.1,
    ):
        super().__init__()
        hidden_sizes = [int(h) for h in hidden_sizes]
        lstm_sizes = hidden_sizes[:lstm_layers]
        if len(set(lstm_sizes)) != 1:
            raise ValueError(f"stacked LSTM layers must share one size, got {lstm_sizes}")
        self.num_joints = int(num_joints)
        self.window_frames = int(window_frames)
        self.input_dim = self.window_frames * self.num_joints
        self.lstm_hidden = lstm_sizes[0]
        self.lstm_layers = int(lstm_layers)
        self.lstm = nn.LSTM(
            self.input_dim,
            self.lstm_hidden,
            num_layers=self.lstm_layers,
            batch_first=True,
            dropout=dropout if self.lstm_layers > 1 else 0.0,
        )
        layers: list[nn.Module] = [nn.Dropout(dropout)]
        prev = self.lstm_hidden
        for h in hidden_sizes[lstm_layers:]:
            layers += [nn.Linear(prev, h), nn.ELU(), nn.Dropout(dropout)]
            prev = h
        layers.append(nn.Linear(prev, self.num_joints))
        self.head = nn.Sequential(*layers)
        self.register_buffer("q_mean", torch.zeros(self.num_joints))
        self.register_buffer("q_std", torch.ones(self.num_joints))

    def set_normalisation(self, mean, std) -> None:
        self.q_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.q_std.copy_(torch.as_tensor(std, dtype=torch.float32))

    def initial_state(self, batch: int, device=None) -> tuple[torch.Tensor, torch.Tensor]:
        z = torch.zeros(
            self.lstm_layers, batch, self.lstm_hidden, device=device if device is not None else self.q_mean.device
        )
        return z, z.clone()

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        shape = x.shape
        xf = x.reshape(shape[:-1] + (self.window_frames, self.num_joints))
        return ((xf - self.q_mean) / self.q_std).reshape(shape)

    def forward_logits(self, x: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor] | None = None):
        """Logits (B, T, K) and the final LSTM state; ``state`` None starts from zeros."""
        if state is None:
            state = self.initial_state(x.shape[0], x.device)
        out, new_state = self.lstm(self.normalise(x), state)
        return self.head(out), new_state

    def forward(self, x: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor] | None = None):
        """Relaxation levels w (B, T, K) in [0, 1] (1 active, 0 weightless) and the final state."""
        logits, new_state = self.forward_logits(x, state)
        return torch.sigmoid(logits), new_state


class WMExportable(nn.Module):
    """Explicit-state wrapper for export: (x, h0, c0) → (w, h1, c1), nothing optional."""

    def __init__(self, net: WMNet):
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor, h0: torch.Tensor, c0: torch.Tensor):
        w, (h1, c1) = self.net(x, (h0, c0))
        return w, h1, c1


def build_model(config, num_joints: int) -> WMNet:
    return WMNet(num_joints, config.window_frames, config.hidden_sizes, config.lstm_layers, config.dropout)
