"""FisherRF (Jiang et al., ECCV 2024): next-best view by expected information gain on the splat.

For a camera v, the Fisher diagonal H_v[j] = sum_p (d sum_c I_v[p, c] / d theta_j)^2 (one squared
gradient per pixel, FisherRF's rasterizer convention; vista.splat.renderer.fisher_diagonal) over
the training parameters theta: means, SH DC, SH rest, log-scales, opacity logits (rotations only
when asked: `params` includes "quats"). Then

    H_train = sum over training views of H_v
    score(v) = sum_j H_v[j] / (H_train[j] + damping),  damping = 1e-6
    select: greedy; after each pick H_train += H_pick and every remaining candidate is rescored.

Decisions:
- The Fisher diagonal is taken w.r.t. the parameters the trainer optimises (`wrt="training"`:
  log-scales and opacity logits, with the renderer's chain-rule factors), at the model's full SH
  degree, on a black background (the background adds no parameter dependence beyond T_final,
  which is there either way).
- Candidate diagonals are cached for the greedy loop when B * P * 4 bytes fit in `cache_bytes`
  (default 4 GiB); otherwise each greedy step re-renders the candidates one at a time, keeping
  one diagonal in memory (same numbers, k times the work). Either way the per-view work is one forward + one Fisher backward in the kernels.
- The product path is `vista.splat.renderer.fisher_diagonal` (Warp kernels); when the Warp
  renderer is not importable the dense torch twin `fisher_diagonal_reference` stands in, which
  is exact but only for tiny images.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

from vista.cameras import Cameras
from vista.checks import check_positive
from vista.score.base import Scorer, ScoringState

PARAMETERS = ("means", "sh_dc", "sh_rest", "log_scales", "opacity_logits", "quats")
DEFAULT_PARAMETERS = ("means", "sh_dc", "sh_rest", "log_scales", "opacity_logits")


def default_fisher() -> Callable:
    """The Warp `fisher_diagonal`, or the dense torch twin when the renderer is not importable."""
    try:
        from vista.splat.renderer import fisher_diagonal
    except ImportError:
        from vista.splat.reference import fisher_diagonal_reference as fisher_diagonal
    return fisher_diagonal


def model_inputs(model) -> dict:
    """Detached rasterizer inputs of a GaussianModel (activated scales / opacities, all SH)."""
    with torch.no_grad():
        return {
            "means": model.means.detach(),
            "quats": model.normalized_quats().detach(),
            "scales": model.scales().detach(),
            "opacities": model.opacities().detach(),
            "colors": model.sh.detach(),
            "sh_degree": int(model.sh_degree),
        }


class FisherRFScorer(Scorer):
    """FisherRF expected information gain (module docstring).

    Args:
        params: which parameter groups enter the Fisher diagonal (subset of PARAMETERS).
        damping: lambda in H_train + lambda.
        cache_bytes: memory allowed for caching the candidates' diagonals during greedy selection.
        fisher: the Fisher-diagonal function (default: `default_fisher()`).
    """

    name = "fisherrf"

    def __init__(
        self,
        params: Sequence[str] = DEFAULT_PARAMETERS,
        damping: float = 1e-6,
        cache_bytes: int = 4 << 30,
        fisher: Callable | None = None,
    ):
        params = tuple(params)
        unknown = [p for p in params if p not in PARAMETERS]
        if unknown or not params:
            raise ValueError(f"params: expected a non-empty subset of {list(PARAMETERS)}, got {list(params)}")
        check_positive(damping, "damping")
        self.params = params
        self.damping = float(damping)
        self.cache_bytes = int(cache_bytes)
        self.fisher = fisher or default_fisher()

    def view_fisher(self, inputs: dict, camera: Cameras) -> torch.Tensor:
        """Flattened Fisher diagonal [P] of one camera (a Cameras of length 1) over `self.params`."""
        diag = self.fisher(
            inputs["means"], inputs["quats"], inputs["scales"], inputs["opacities"], inputs["colors"],
            camera.to(inputs["means"].device), sh_degree=inputs["sh_degree"], wrt="training",
        )
        parts = {
            "means": diag["means"],
            "sh_dc": diag["sh"][:, :1],
            "sh_rest": diag["sh"][:, 1:],
            "log_scales": diag["scales"],
            "opacity_logits": diag["opacities"],
            "quats": diag["quats"],
        }
        return torch.cat([parts[name].reshape(-1) for name in self.params])

    def train_fisher(self, state: ScoringState, inputs: dict | None = None) -> torch.Tensor:
        """H_train [P]: sum of the training cameras' diagonals."""
        inputs = inputs or model_inputs(state.model)
        total = None
        train = state.train
        for index in range(len(train)):  # one render per training view: views, not pixels
            h = self.view_fisher(inputs, train[index])
            total = h if total is None else total + h
        if total is None:  # no training view yet: no information anywhere
            total = torch.zeros(self.parameter_count(inputs), device=inputs["means"].device)
        return total

    def parameter_count(self, inputs: dict) -> int:
        """P, the length of the flattened diagonal for these inputs and `self.params`."""
        n, k = inputs["means"].shape[0], inputs["colors"].shape[1]
        sizes = {"means": 3, "sh_dc": 3, "sh_rest": 3 * (k - 1), "log_scales": 3, "opacity_logits": 1, "quats": 4}
        return n * sum(sizes[name] for name in self.params)

    def _candidate_fisher(self, inputs: dict, candidates: Cameras, b: int) -> torch.Tensor:
        return self.view_fisher(inputs, candidates[b])

    def _candidate_fishers(self, inputs: dict, candidates: Cameras) -> torch.Tensor:
        # The rasterizer renders one camera per call, so candidates are a loop over views; each
        # view is kernel launches over pixels and Gaussians. Rows are filled in place: the peak
        # is the [B, P] result plus one view, not twice the result.
        out = None
        for b in range(len(candidates)):
            h = self._candidate_fisher(inputs, candidates, b)
            if out is None:
                out = torch.empty((len(candidates), h.numel()), dtype=h.dtype, device=h.device)
            out[b] = h
        return out

    def _gains(self, h_views: torch.Tensor, h_train: torch.Tensor) -> torch.Tensor:
        """[B] sum_j H_v[j] / (H_train[j] + damping) for stacked diagonals [B, P]."""
        return (h_views / (h_train + self.damping)[None, :]).sum(dim=1)

    def score(self, state: ScoringState, candidates: Cameras) -> torch.Tensor:
        """[B] expected information gain of each candidate given the training views."""
        inputs = model_inputs(state.model)
        if len(candidates) == 0:
            return torch.zeros(0, device=inputs["means"].device)
        h_train = self.train_fisher(state, inputs)
        return self._gains(self._candidate_fishers(inputs, candidates), h_train).float()

    def select(self, state: ScoringState, candidates: Cameras, k: int) -> list[int]:
        """Greedy batch: pick the best, add its diagonal to H_train, rescore, k times."""
        if k > len(candidates):
            raise ValueError(f"k: asked for {k} views from a pool of {len(candidates)}")
        inputs = model_inputs(state.model)
        h_train = self.train_fisher(state, inputs).clone()
        size = int(h_train.numel()) * 4 * len(candidates)
        cached = self._candidate_fishers(inputs, candidates) if size <= self.cache_bytes else None
        picked: list[int] = []
        for _ in range(k):
            if cached is not None:
                gains = self._gains(cached, h_train).double()
            else:  # stream: one candidate's diagonal in memory at a time
                gains = torch.cat([self._gains(self._candidate_fisher(inputs, candidates, b)[None], h_train)
                                   for b in range(len(candidates))]).double()
            if not picked:
                self.last_scores = gains.cpu()
            if picked:
                gains[picked] = -torch.inf
            best = int(torch.argmax(gains))  # first maximum: ties go to the lower index
            picked.append(best)
            h_train += cached[best] if cached is not None else self._candidate_fisher(inputs, candidates, best)
        return picked
