"""The learned grasp proposer: a torch module scoring every slot pair for a force.

:class:`GraspProposer` is an SB3 features extractor (pass it through
``policy_kwargs``; :class:`ProposerPolicy` does). For an observation of
``forceplan/BaxterForceSequence-v0`` it computes one logit per slot pair:

    logit_j = keep_l·[left_j = current left] + keep_r·[right_j = current right]
              - future_weight·future_r(j) + gain·stability_j(force, board)
              + preference_j(observation)

``future_r(j)`` (buffer, zero until :meth:`GraspProposer.set_future`) is the
expected number of gripper moves still to come after choosing pair j with r
forces left, when the future forces are drawn from the task category's
distribution and their verdicts are *predicted* by the stability head
(:func:`future_moves`; no stability check is spent). With ``future_weight``
equal to the keep terms, the masked argmax is the cheapest move now plus the
predicted moves to come: a pair that resists many forces of the category, or
whose failure a one-gripper move can repair, wins ties and may be worth one
extra move now.

``stability_j`` is a head trained to predict the Eq. 1 verdict of pair j
(supervised on the environment's masks, :mod:`forceplan.training.train`), the keep terms
start at a greedy-like prior (moving a gripper costs ``e^-keep``) and PPO tunes
everything. Its features are [logits (P), context (hidden)]: the policy reads
the logits as its action logits and the value head reads both.

:class:`LearnedProposer` adapts a checkpoint to the planner's
:data:`forceplan.planner.sequence.problem.Proposer` signature. The proposer only proposes; every
proposal is still checked by the planner.
"""

from __future__ import annotations

import logging
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from forceplan.planner.errors import ForceplanError
from forceplan.planner.task import Task

log = logging.getLogger(__name__)

MAX_FORCES = 64  # forceplan.envs.force_sequence.MAX_FORCES (the observation's progress scale)
DEFAULT_CHECKPOINT = Path(str(files("forceplan.policies"))) / "checkpoints" / "proposer.zip"
#: Stability head over 1,024 slot pairs (configs/training_offline.yaml), for seeding min-regrasp.
OFFLINE_CHECKPOINT = Path(str(files("forceplan.policies"))) / "checkpoints" / "proposer_offline.zip"


class ProposerError(ForceplanError):
    """A proposer checkpoint is missing, unreadable or does not fit the task."""


def _scale_inputs(force: th.Tensor, board: th.Tensor) -> th.Tensor:
    """Network input from the ``force`` (B, 9) and ``board`` (B, 4) observations. (B, 13)."""
    f = th.cat([force[:, :3] * 4.0, force[:, 3:6] / 30.0, force[:, 6:9] / 10.0], dim=1)
    b = th.cat([board[:, :1], board[:, 1:3] * 2.0, board[:, 3:4]], dim=1)
    return th.cat([f, b], dim=1)


class GraspProposer(BaseFeaturesExtractor):
    """Scores every slot pair of the environment for the revealed force.

    Args:
        observation_space: The environment's Dict observation space.
        pair_slots: The environment's slot pairs (left slot, right slot). Shape (P, 2).
        hidden: Width of the hidden layers.
        keep_prior: Initial logit bonus for keeping each gripper's slot.
        future_weight: Initial logit cost per predicted future move (default ``keep_prior``).
        stability_gain: Initial weight of the stability logits of the revealed force.
        slot_features: Features of every grasp slot (:attr:`forceplan.envs.slots.SlotSpace.slot_features`,
            shape (S, 5)); given, the proposer also has a pair-conditioned stability head
            (:attr:`pair_head`, :class:`forceplan.policies.pair_stability.PairStability`) that
            scores any grasp pair, not only the listed ones.
        pair_hidden: Width of the pair head's hidden layers.
        pair_wrench_box: The grip's wrench box [lower (6), upper (6)]; given, the pair head
            also reads bounds on the grip wrenches' box ratio
            (:func:`forceplan.policies.pair_stability.grip_ratio_features`).

    The features are [logits (P), context (hidden)], ``features_dim = P + hidden``.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        pair_slots: list[list[int]] | np.ndarray,
        hidden: int = 128,
        keep_prior: float = 4.0,
        future_weight: float | None = None,
        stability_gain: float = 1.0,
        slot_features: list[list[float]] | np.ndarray | None = None,
        pair_hidden: int = 128,
        pair_wrench_box: list[float] | None = None,
    ) -> None:
        from forceplan.policies.pair_stability import PairStability

        pairs = np.asarray(pair_slots, dtype=np.int64).reshape(-1, 2)
        P = len(pairs)
        super().__init__(observation_space, features_dim=P + hidden)
        n_slot_values = int(observation_space["slots"].nvec[0])  # slots + "none"
        self.n_pairs = P
        self.n_slot_values = n_slot_values
        self.stability = nn.Sequential(
            nn.Linear(13, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, P),
        )
        ctx_in = 13 + 12 + 2
        self.context = nn.Sequential(
            nn.Linear(ctx_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()
        )
        self.preference = nn.Linear(hidden, P)
        nn.init.zeros_(self.preference.weight)
        nn.init.zeros_(self.preference.bias)
        self.keep = nn.Parameter(th.tensor([keep_prior, keep_prior], dtype=th.float32))
        self.gain = nn.Parameter(th.tensor(float(stability_gain)))
        fw = keep_prior if future_weight is None else future_weight
        self.future_weight = nn.Parameter(th.tensor(float(fw)))
        self.register_buffer("future", th.zeros(MAX_FORCES, P))  # future[r, j]: r forces left
        eye = th.eye(n_slot_values)
        self.register_buffer(
            "left_onehot", eye[th.as_tensor(pairs[:, 0])].T.contiguous()
        )  # (S+1, P)
        self.register_buffer("right_onehot", eye[th.as_tensor(pairs[:, 1])].T.contiguous())
        self.register_buffer("pair_slots", th.as_tensor(pairs))
        self.pair_head: PairStability | None = (
            PairStability(slot_features, pair_hidden, pair_wrench_box)
            if slot_features is not None
            else None
        )

    def stability_logits(self, force: th.Tensor, board: th.Tensor) -> th.Tensor:
        """Predicted log-odds that each pair resists the force. (B, 9), (B, 4) -> (B, P)."""
        return self.stability(_scale_inputs(force, board))

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        force, board = observations["force"], observations["board"]
        slots = observations["slots"]  # preprocessed by SB3: one-hot, (B, 2 (S+1))
        S1 = self.n_slot_values
        if slots.shape[-1] != 2 * S1:  # raw indices (standalone use)
            oh = nn.functional.one_hot(slots.long(), S1).float()
            slots = oh.reshape(oh.shape[0], -1)
        keep_l = slots[:, :S1] @ self.left_onehot
        keep_r = slots[:, S1:] @ self.right_onehot
        x = _scale_inputs(force, board)
        stab = self.stability(x)
        ctx = self.context(
            th.cat([x, observations["grasps"].reshape(len(x), -1), observations["progress"]], dim=1)
        )
        prog = observations["progress"]
        left = (
            th.round(prog[:, 1] * MAX_FORCES * (1.0 - prog[:, 0])).long() - 1
        )  # forces after this one
        fut = self.future[left.clamp(0, MAX_FORCES - 1)]
        logits = (
            self.keep[0] * keep_l
            + self.keep[1] * keep_r
            - self.future_weight * fut
            + self.gain * stab
            + self.preference(ctx)
        )
        return th.cat([logits, ctx], dim=1)

    def set_future(self, table: np.ndarray) -> None:
        """Set ``future`` (shape (r_max, P) or fewer rows; later rows repeat the last growth)."""
        t = np.asarray(table, dtype=np.float32)
        full = np.zeros((MAX_FORCES, self.n_pairs), dtype=np.float32)
        n = min(len(t), MAX_FORCES)
        full[:n] = t[:n]
        if n < MAX_FORCES and n >= 2:  # extrapolate linearly
            full[n:] = t[n - 1] + (t[n - 1] - t[n - 2]) * np.arange(1, MAX_FORCES - n + 1)[:, None]
        self.future.copy_(th.as_tensor(full))

    def slot_marginals(self, logits: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Per-gripper distributions over grasp slots from pair logits (B, P) -> 2 × (B, S+1)."""
        p = th.softmax(logits, dim=-1)
        return p @ self.left_onehot.T, p @ self.right_onehot.T


def category_inputs(
    categories: list[str] | tuple[str, ...], tasks: int, seed: int, mass: str | float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Encoded forces and boards of ``tasks`` tasks per category (seeds ``seed + index``).

    A sample of the categories' force distribution for :func:`future_moves`
    (use training seeds, below 1,000,000). Returns (force (N, 9), board (N, 4)).
    """
    from forceplan.envs.force_sequence import encode_board, encode_force
    from forceplan.planner.taskgen import generate_tasks

    F, B = [], []
    for ci, c in enumerate(categories):
        for t in generate_tasks(c, tasks, seed + ci, mass=mass):
            for f in t.forces:
                F.append(encode_force(f))
                B.append(encode_board(t.board))
    return np.array(F, dtype=np.float32), np.array(B, dtype=np.float32)


def pair_moves(pair_slots: np.ndarray) -> np.ndarray:
    """Gripper moves between every two slot pairs. Shape (P, P)."""
    s = np.asarray(pair_slots)
    return (s[:, None, 0] != s[None, :, 0]).astype(float) + (s[:, None, 1] != s[None, :, 1])


def future_moves(
    stable: np.ndarray, pair_slots: np.ndarray, horizon: int = MAX_FORCES
) -> np.ndarray:
    """Expected gripper moves to come, per pair and number of forces left.

    The forces to come are drawn uniformly from the columns of ``stable`` (a
    sample of the category's forces with predicted verdicts); after each, the
    pair is kept while it resists, else the pair minimising moves + expected
    moves to come is taken (finite-horizon dynamic programming).

    Args:
        stable: Predicted verdicts, pairs x sampled forces. Shape (P, N) bool.
        pair_slots: The slot pairs. Shape (P, 2).
        horizon: Rows of the result.

    Returns:
        ``V[r, j]``: expected moves over r more forces after holding pair j. Shape (horizon, P).
    """
    M = pair_moves(pair_slots)
    P, N = stable.shape
    V = [np.zeros(P)]
    cols = [np.flatnonzero(stable[:, f]) for f in range(N)]
    for _ in range(horizon - 1):
        Vp = V[-1]
        tot = np.zeros(P)
        for f, st in enumerate(cols):
            if not st.size:
                tot += Vp
                continue
            best = (M[:, st] + Vp[st][None]).min(axis=1)
            tot += np.where(stable[:, f], Vp, best)
        V.append(tot / N)
    return np.array(V)


def predicted_future(
    net: GraspProposer, F: np.ndarray, B: np.ndarray, threshold: float, horizon: int = MAX_FORCES
) -> np.ndarray:
    """:func:`future_moves` with the verdicts predicted by the stability head (logit > threshold)."""
    with th.no_grad():
        z = net.stability_logits(th.as_tensor(F), th.as_tensor(B)).numpy()
    return future_moves(z.T > threshold, net.pair_slots.cpu().numpy(), horizon)


def _relax(V: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """min over c' of V[c'] + moves(c' -> c) for every configuration c.

    A move changes one gripper (cost 1, the other key shared) or both (cost 2).

    Args:
        V: Cost per configuration (inf: not reachable). Shape (N,).
        left, right: Per-gripper keys (ints >= 0). Shape (N,) each.
    """
    best = np.full(V.shape, V.min() + 2.0)
    for keys in (left, right):
        g = np.full(int(keys.max()) + 1, np.inf)
        np.minimum.at(g, keys, V)
        best = np.minimum(best, g[keys] + 1.0)
    return np.minimum(best, V)


def through_moves(stable: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Fewest gripper moves of a stable sequence that holds configuration c for some force.

    Forward-backward dynamic programming over the layered graph of min-regrasp
    (one layer per force, a node per configuration stable against it, a link
    costs the grippers it changes): forward[i, c] + backward[i, c], minimised
    over the forces i where c is stable. The configurations on every optimal
    sequence score the optimum; inf where c is on none.

    Args:
        stable: stable[c, i]. Shape (N, m) bool, m >= 1.
        keys: (left, right) identity of each configuration. Shape (N, 2) int >= 0.

    Returns:
        Shape (N,) float.
    """
    S = np.asarray(stable, dtype=bool)
    N, m = S.shape
    kl, kr = keys[:, 0], keys[:, 1]
    fwd = [np.where(S[:, 0], 0.0, np.inf)]
    for i in range(1, m):
        fwd.append(np.where(S[:, i], _relax(fwd[-1], kl, kr), np.inf))
    bwd = [np.where(S[:, m - 1], 0.0, np.inf)]
    for i in range(m - 2, -1, -1):
        bwd.append(np.where(S[:, i], _relax(bwd[-1], kl, kr), np.inf))
    bwd = bwd[::-1]
    return np.min(np.stack([fwd[i] + bwd[i] for i in range(m)]), axis=0)


class _FirstColumns(nn.Module):
    """Takes the first ``n`` features (the pair logits) as the action logits."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.n = n

    def forward(self, x: th.Tensor) -> th.Tensor:
        return x[..., : self.n]


class ProposerPolicy(MaskableActorCriticPolicy):
    """MaskablePPO policy whose action logits are :class:`GraspProposer`'s pair logits.

    Defaults: the extractor is :class:`GraspProposer`, no extra policy layers, a
    64-64 value MLP, no orthogonal re-initialisation (it would erase the priors).
    ``features_extractor_kwargs`` must carry ``pair_slots``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", GraspProposer)
        kwargs.setdefault("net_arch", {"pi": [], "vf": [64, 64]})
        kwargs.setdefault("ortho_init", False)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.action_net = _FirstColumns(self.features_extractor.n_pairs)
        self.optimizer = self.optimizer_class(
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )


def load_checkpoint(
    path: str | Path, policy_class: type, extractor_class: type, kind: str, hint: str
) -> Any:
    """Load a MaskablePPO checkpoint of one of forceplan's policies on the CPU.

    Args:
        path: The checkpoint file.
        policy_class: The policy class, passed by reference (not by the module path
            pickled in the file).
        extractor_class: The features extractor the checkpoint must hold.
        kind: What the checkpoint is, for the messages (``proposer``, ``selector``).
        hint: How to make one, for the message of a missing file.

    Raises:
        ProposerError: the file is missing, unreadable or holds another policy.
    """
    from sb3_contrib import MaskablePPO

    path = Path(path)
    if not path.is_file():
        raise ProposerError(f"{kind} checkpoint {path} does not exist ({hint})")
    try:
        model = MaskablePPO.load(
            str(path), device="cpu", custom_objects={"policy_class": policy_class}
        )
    except Exception as e:  # zip / pickle errors of every kind
        raise ProposerError(f"cannot load {kind} checkpoint {path}: {e}") from e
    if not isinstance(model.policy.features_extractor, extractor_class):
        raise ProposerError(
            f"{path} is not a {kind} checkpoint (features extractor "
            f"{type(model.policy.features_extractor).__name__})"
        )
    return model


def load_model(checkpoint: str | Path | None = None):
    """Load a MaskablePPO proposer checkpoint on the CPU (default: the shipped one).

    Raises:
        ProposerError: the file is missing or is not a proposer checkpoint.
    """
    path = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
    return load_checkpoint(
        path, ProposerPolicy, GraspProposer, "proposer", "train one with `forceplan train`"
    )


class LearnedProposer:
    """The planner's :data:`forceplan.planner.sequence.problem.Proposer`, sampling from a trained proposer.

    ``mode="candidates"`` (the default with a pair head, :meth:`_from_candidates`): every
    candidate configuration at the pose is scored by the pair-conditioned stability head,
    and the proposals are the configurations on the cheapest predicted stable sequences
    over the *whole* candidate set, then per-force draws. ``mode="plan"`` (the default
    without one, :meth:`_planned`): the slot pairs on the cheapest
    stable sequences of the task's forces *as predicted* by the stability head
    (no stability check is spent), then per-force samples. ``mode="sample"``:
    each force gets an equal share of the proposals, drawn without replacement
    from ``softmax(stability_logits / temperature)``. Only slot pairs reachable
    and collision-free at the planner's pose are proposed, drawn with the
    planner's ``rng`` (so a seeded planner stays deterministic). Slots map to arm
    states by the first IK solution of each grasp (:func:`forceplan.envs.slots.slot_states`).

    Args:
        checkpoint: MaskablePPO zip; None for the shipped checkpoint.
        task: The task whose forces the proposals target (see :meth:`bind`).
        temperature: Softmax temperature (> 0) of the per-force draws (``sample``, and
            ``plan``'s remaining budget); lower is greedier.
        mode: ``candidates``: :meth:`_from_candidates` (needs a checkpoint with a pair head);
            ``plan``: :meth:`_planned`; None: ``candidates`` when the checkpoint has a pair
            head, else ``plan``; ``sample``: an equal share per force,
            sampled from the stability distribution; ``rank``: greedy predicted coverage of the task's forces and of
            consecutive force pairs over all arm-state pairs (measured worse, kept for study:
            ``training/README.md``).
        transition_weight: ``rank``: weight of consecutive forces resisted by one pair.
        thresholds: ``plan`` and ``candidates``: stability logits above which a pair is
            predicted stable; one ranking (``plan``) or series of sequences (``candidates``)
            per threshold, interleaved.
        path_share: ``candidates``: most of the proposals taken from predicted sequences
            (the rest: per-force draws).
        sequences: ``candidates``: most layered searches per threshold.
        robust: ``candidates``: interleave the configurations predicted to resist the most
            forces (highest mean predicted probability) with the sequence rankings.
    """

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        task: Task | None = None,
        temperature: float = 0.5,
        mode: str | None = None,
        transition_weight: float = 2.0,
        thresholds: tuple[float, ...] = (0.0, -2.0, 2.0),
        path_share: float = 0.6,
        sequences: int = 8,
        robust: bool = True,
        _model: Any = None,
    ) -> None:
        if temperature <= 0:
            raise ProposerError(f"temperature must be > 0, got {temperature}")
        if mode not in (None, "candidates", "plan", "rank", "sample"):
            raise ProposerError(
                f"mode must be 'candidates', 'plan', 'rank' or 'sample', got {mode!r}"
            )
        if not 0.0 <= path_share <= 1.0:
            raise ProposerError(f"path_share must be in [0, 1], got {path_share}")
        self.thresholds = tuple(float(x) for x in thresholds)
        self.transition_weight = float(transition_weight)
        self.path_share = float(path_share)
        self.sequences = int(sequences)
        self.robust = bool(robust)
        self.model = _model if _model is not None else load_model(checkpoint)
        self.net: GraspProposer = self.model.policy.features_extractor
        self.net.eval()
        has_head = getattr(self.net, "pair_head", None) is not None
        if mode is None:
            mode = "candidates" if has_head else "plan"
        if mode == "candidates" and not has_head:
            raise ProposerError(
                "mode 'candidates' needs a checkpoint with a pair-conditioned stability head "
                "(train with pretrain.pair_epochs > 0, configs/training_offline.yaml)"
            )
        self.mode = mode
        self._cand: tuple[int, np.ndarray, np.ndarray] | None = None
        self.pair_slots = self.net.pair_slots.cpu().numpy()
        self.task = task
        self.temperature = float(temperature)
        self._probs: np.ndarray | None = None

    def bind(self, task: Task) -> LearnedProposer:
        """A proposer for ``task`` sharing this one's network."""
        return LearnedProposer(
            task=task,
            temperature=self.temperature,
            mode=self.mode,
            transition_weight=self.transition_weight,
            thresholds=self.thresholds,
            path_share=self.path_share,
            sequences=self.sequences,
            robust=self.robust,
            _model=self.model,
        )

    def logits(self, task: Task) -> np.ndarray:
        """Stability logits of every slot pair for every force of ``task``. Shape (m, P)."""
        from forceplan.envs.force_sequence import encode_board, encode_force

        f = th.as_tensor(np.stack([encode_force(x) for x in task.forces]))
        b = th.as_tensor(np.repeat(encode_board(task.board)[None], len(task.forces), axis=0))
        with th.no_grad():
            return self.net.stability_logits(f, b).numpy().astype(np.float64)

    def probabilities(self, task: Task) -> np.ndarray:
        """Proposal distribution over slot pairs for each force. Shape (m, P), rows sum to 1."""
        z = self.logits(task) / self.temperature
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        return p / p.sum(axis=1, keepdims=True)

    def __call__(self, reach: Any, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` (left state, right state) proposals for the bound task. Shape (n', 2), n' <= n.

        ``mode="plan"``: :meth:`_planned`. ``mode="sample"``: an equal share per force drawn
        from :meth:`probabilities` over the slot pairs. ``mode="rank"``: :meth:`_ranked`.
        """
        if self.task is None:
            raise ProposerError("LearnedProposer needs a task: use proposer.bind(task)")
        if n <= 0:
            return np.zeros((0, 2), dtype=int)
        if self.mode == "candidates":
            return self._from_candidates(reach, rng, n)
        if self.mode == "rank":
            return self._ranked(reach, rng, n)
        if self.mode == "plan":
            return self._planned(reach, rng, n)
        return self._sampled(reach, rng, n)

    def candidate_logits(self, reach: Any) -> tuple[np.ndarray, np.ndarray]:
        """The pair head's logits of every candidate configuration for every force of the task.

        Candidates: every compatible, collision-free (left state, right state) pair at the
        pose (``reach.free_matrix()``); a configuration is scored by its two grasps (one
        evaluation per distinct grasp pair). Cached for the last ``reach``.

        Returns:
            pairs: The candidates. Shape (Q, 2) int.
            logits: Shape (m, Q) float64.
        """
        from forceplan.envs.force_sequence import encode_board, encode_force

        if self._cand is not None and self._cand[0] == id(reach):
            return self._cand[1], self._cand[2]
        head = self.net.pair_head
        if head is None:
            raise ProposerError("this checkpoint has no pair-conditioned stability head")
        if self.task is None:
            raise ProposerError("LearnedProposer needs a task: use proposer.bind(task)")
        pairs = np.argwhere(reach.free_matrix())
        gl = np.asarray(reach.grasp_of["left"])[pairs[:, 0]]
        gr = np.asarray(reach.grasp_of["right"])[pairs[:, 1]]
        S = head.n_slots
        if len(pairs) and max(int(gl.max()), int(gr.max())) >= S:
            raise ProposerError(
                f"the pair head knows {S} grasp slots, the task's grasp set has more: retrain"
            )
        code, inv = np.unique(gl * S + gr, return_inverse=True)
        f = np.stack([encode_force(x) for x in self.task.forces])
        # the weight at the candidates' pose (for the pair head's grip-ratio input)
        pose = getattr(reach, "pose", None)
        weight = None if pose is None else self.task.board.gravity_wrench(np.array(pose))
        z = head.grid(f, encode_board(self.task.board), code // S, code % S, weight)
        z = z[:, inv.reshape(-1)]
        self._cand = (id(reach), pairs, z)
        return pairs, z

    def _from_candidates(self, reach: Any, rng: np.random.Generator, n: int) -> np.ndarray:
        """Configurations on predicted cheapest stable sequences over the whole candidate set.

        With the pair head's logits of every candidate (:meth:`candidate_logits`), for each
        threshold τ of ``thresholds`` in turn (a neutral, a lenient and a strict reading of
        the head), the exact layered search (:func:`forceplan.planner.sequence.search.search_layers`)
        runs on the *predicted* verdicts (logit > τ); the configurations of its optimal
        sequence are proposed and barred from τ's later searches, so each search finds the
        next cheapest predicted sequence of other configurations (up to ``sequences``
        searches per threshold). Then come the configurations on any predicted sequence,
        fewest predicted moves through them first (:func:`through_moves`, thresholds
        interleaved, and with ``robust`` interleaved with the configurations predicted to
        resist the most forces). Up to ``path_share`` of ``n`` come from these sequences; the rest go
        round-robin over the forces, each
        drawing without replacement from ``softmax(logits / temperature)`` (the pairs
        predicted surest to resist it). No stability check is spent; candidates are
        visited in a random order drawn from ``rng`` (ties of the search at random).
        """
        from forceplan.planner.sequence.search import search_layers

        pairs, z = self.candidate_logits(reach)
        Q = len(pairs)
        if not Q:
            return np.zeros((0, 2), dtype=int)
        perm = rng.permutation(Q)
        pairs, z = pairs[perm], z[:, perm]
        out: list[int] = []
        seen = np.zeros(Q, dtype=bool)
        n = min(n, Q)
        n_path = int(round(n * self.path_share))
        allowed = {tau: np.ones(Q, dtype=bool) for tau in self.thresholds}
        live = [tau for tau in self.thresholds if (z > tau).any(axis=1).all()]
        weights = np.ones(2)

        def take(cs: Any) -> None:
            for c in cs:
                if not seen[c] and len(out) < n_path:
                    seen[c] = True
                    out.append(int(c))

        searches = {tau: 0 for tau in live}
        r = 0
        while len(out) < n_path and live:
            tau = live[r % len(live)]
            r += 1
            if searches[tau] >= self.sequences:
                if all(v >= self.sequences for v in searches.values()):
                    break
                continue
            searches[tau] += 1
            S = (z > tau).T & allowed[tau][:, None]
            rows = np.flatnonzero(S.any(axis=1))
            path = search_layers(S[rows], pairs[rows], weights) if rows.size else None
            if path is None:
                searches[tau] = self.sequences
                continue
            nodes = rows[path.nodes]
            take(dict.fromkeys(int(x) for x in nodes))
            allowed[tau][nodes] = False
        # then every configuration on a predicted sequence, by that sequence's predicted moves
        # (fewest first; ties: higher mean predicted probability, then at random)
        pm = (1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))).mean(axis=0)
        rankings = []
        for tau in live:
            if len(out) >= n_path:
                break
            c = through_moves((z > tau).T, pairs)
            order = np.lexsort((-pm, c))
            rankings.append(order[np.isfinite(c[order])])
        if self.robust:  # the configurations predicted to resist the most forces
            rankings.append(np.argsort(-pm, kind="stable"))
        for k in range(max((len(x) for x in rankings), default=0)):
            if len(out) >= n_path:
                break
            take([int(x[k]) for x in rankings if k < len(x)])
        # the rest: round-robin over the forces, Gumbel top-k of each force's distribution
        zt = z / self.temperature
        orders = np.argsort(-(zt + rng.gumbel(size=zt.shape)), axis=1)
        m = len(orders)
        ptr = np.zeros(m, dtype=int)
        i = 0
        while len(out) < n:
            row = orders[i]
            while ptr[i] < Q and seen[row[ptr[i]]]:
                ptr[i] += 1
            if ptr[i] < Q:
                seen[row[ptr[i]]] = True
                out.append(int(row[ptr[i]]))
            i = (i + 1) % m
        return pairs[np.array(out, dtype=int)].reshape(-1, 2)

    def state_order(self, reach: Any, force_index: int, rng: np.random.Generator) -> np.ndarray:
        """A random proposal order of (left state, right state) pairs for one force of the
        bound task, drawn without replacement from the proposal distribution: over every
        candidate configuration (``candidates``) or over the listed slot pairs reachable at
        the pose (the other modes, arm states by first IK solution). Shape (K, 2) int."""
        if self.task is None:
            raise ProposerError("LearnedProposer needs a task: use proposer.bind(task)")
        if self.mode == "candidates":
            pairs, z = self.candidate_logits(reach)
            zt = z[force_index] / self.temperature
            return pairs[np.argsort(-(zt + rng.gumbel(size=zt.shape)))]
        from forceplan.envs.slots import slot_states

        cand = slot_states(reach, self.pair_slots)[self.order(self.task, force_index, rng)]
        return cand[(cand >= 0).all(axis=1)]

    def _planned(self, reach: Any, rng: np.random.Generator, n: int) -> np.ndarray:
        """Slot pairs on the predicted cheapest stable sequences first, then per-force samples.

        For each threshold τ of ``thresholds``, the pairs whose stability logit exceeds τ
        are the predicted stable ones; :func:`through_moves` scores every pair by the
        fewest predicted gripper moves of a sequence through it, and the pairs on some
        predicted sequence are ranked by that score (ties: higher mean predicted
        probability, then at random). The rankings of the thresholds are interleaved
        (a strict, a neutral and a lenient reading of the head), and what budget is left
        goes round-robin over the forces, each drawing without replacement from
        ``softmax(logits / temperature)``. Candidates: the network's slot pairs reachable
        and collision-free at the planner's pose (arm states by first IK solution).
        """
        from forceplan.envs.slots import slot_states

        states = slot_states(reach, self.pair_slots)
        ok = np.flatnonzero((states >= 0).all(axis=1))
        ok = ok[[reach.pair_free(int(a), int(b)) for a, b in states[ok]]]
        if not ok.size:
            return np.zeros((0, 2), dtype=int)
        keys = states[ok]
        z = self.logits(self.task)[:, ok]  # (m, Q)
        pm = (1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))).mean(axis=0)
        tie = rng.random(len(ok))
        rankings = []
        for tau in self.thresholds:
            S = (z > tau).T
            if not S.any(axis=0).all():  # a force no pair is predicted to resist
                continue
            c = through_moves(S, keys)
            order = np.lexsort((tie, -pm, c))
            rankings.append(order[np.isfinite(c[order])])
        out: list[int] = []
        seen: set[int] = set()
        for r in range(max((len(x) for x in rankings), default=0)):
            for x in rankings:
                if r < len(x) and int(x[r]) not in seen and len(out) < n:
                    seen.add(int(x[r]))
                    out.append(int(x[r]))
        # the rest: round-robin over the forces, Gumbel top-k of each force's distribution
        zt = z / self.temperature
        logp = zt - zt.max(axis=1, keepdims=True)
        logp -= np.log(np.exp(logp).sum(axis=1, keepdims=True))
        orders = np.argsort(-(logp + rng.gumbel(size=logp.shape)), axis=1)
        m = len(orders)
        ptr = np.zeros(m, dtype=int)
        i = 0
        while len(out) < min(n, len(ok)):
            row = orders[i]
            while ptr[i] < len(row) and int(row[ptr[i]]) in seen:
                ptr[i] += 1
            if ptr[i] < len(row):
                seen.add(int(row[ptr[i]]))
                out.append(int(row[ptr[i]]))
            i = (i + 1) % m
        return keys[np.array(out, dtype=int)].reshape(-1, 2)

    def pair_scores(self, task: Task) -> np.ndarray:
        """Predicted number of the task's forces each slot pair resists (sum of the
        predicted probabilities; no stability check). Shape (P,)."""
        z = self.logits(task)
        return (1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))).sum(axis=0)

    def _ranked(self, reach: Any, rng: np.random.Generator, n: int) -> np.ndarray:
        """Greedy weighted coverage of the task's forces by predicted probabilities.

        Each step takes the candidate maximising ``sum_i p_ji / (1 + c_i)`` plus
        ``transition_weight`` x the same sum over consecutive force pairs
        (``p_ji p_j,i+1``), where ``c_i`` is the predicted coverage by the pairs
        already chosen, so the proposals cover every force, favouring pairs that
        resist many (and consecutive) ones.
        Candidates: every collision-free compatible arm-state pair; a pair of the
        network's list (first IK solutions) gets its own probabilities, any other
        ``discount`` x the lesser of its two slots' best listed probabilities.
        """
        from forceplan.envs.slots import slot_states

        discount = 0.9
        z = self.logits(self.task)  # (m, P)
        prob = 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))
        allp = np.argwhere(reach.compatible)
        if not len(allp):
            return np.zeros((0, 2), dtype=int)
        gl = np.array([s.grasp for s in reach.states["left"]], dtype=int)
        gr = np.array([s.grasp for s in reach.states["right"]], dtype=int)
        S1 = max(int(self.pair_slots.max()), int(gl.max()), int(gr.max())) + 1
        m = prob.shape[0]
        sl = np.zeros((S1, m))
        sr = np.zeros((S1, m))
        np.maximum.at(sl, self.pair_slots[:, 0], prob.T)
        np.maximum.at(sr, self.pair_slots[:, 1], prob.T)
        est = discount * np.minimum(sl[gl[allp[:, 0]]], sr[gr[allp[:, 1]]])  # (Q, m)
        nr = reach.compatible.shape[1]
        states = slot_states(reach, self.pair_slots)
        ok = np.flatnonzero((states >= 0).all(axis=1))
        where = {int(k): q for q, k in enumerate(allp[:, 0] * nr + allp[:, 1])}
        for j in ok:
            q = where.get(int(states[j, 0] * nr + states[j, 1]))
            if q is not None:
                est[q] = prob.T[j]
        free = np.array([reach.pair_free(int(a), int(b)) for a, b in allp])
        cand, est = allp[free], est[free]
        est = est + 1e-9 * rng.random(est.shape)  # random ties
        # consecutive forces resisted by one pair: what saves gripper moves
        feat = np.concatenate([est, self.transition_weight * est[:, :-1] * est[:, 1:]], axis=1)
        taken = np.zeros(len(cand), dtype=bool)
        cover = np.zeros(feat.shape[1])
        out = []
        for _ in range(min(n, len(cand))):
            v = feat @ (1.0 / (1.0 + cover))
            v[taken] = -1.0
            q = int(np.argmax(v))
            taken[q] = True
            cover += (
                feat[q] / max(self.transition_weight, 1.0) * np.r_[np.ones(m), np.full(m - 1, 1.0)]
            )
            out.append(q)
        return cand[np.array(out, dtype=int)].reshape(-1, 2)

    def _sampled(self, reach: Any, rng: np.random.Generator, n: int) -> np.ndarray:
        from forceplan.envs.slots import slot_states

        states = slot_states(reach, self.pair_slots)
        valid = (states >= 0).all(axis=1)
        if not valid.any():
            return np.zeros((0, 2), dtype=int)
        if self._probs is None:
            self._probs = self.probabilities(self.task)
        m = len(self._probs)
        quota = [n // m + (1 if i < n % m else 0) for i in range(m)]
        chosen: list[np.ndarray] = []
        for i in range(m):
            if quota[i] == 0:
                continue
            p = np.where(valid, self._probs[i], 0.0)
            p /= p.sum()
            k = min(quota[i], int((p > 0).sum()))
            chosen.append(rng.choice(len(p), size=k, replace=False, p=p))
        return states[np.concatenate(chosen)]

    def order(self, task: Task, force_index: int, rng: np.random.Generator) -> np.ndarray:
        """A random proposal order of all slot pairs for one force (sampling without
        replacement from the proposal distribution). Shape (P,) int."""
        if self._probs is None or self.task is not task:
            probs = self.probabilities(task)
        else:
            probs = self._probs
        p = probs[force_index]
        # Gumbel top-k == sequential sampling without replacement
        g = rng.gumbel(size=len(p))
        return np.argsort(-(np.log(np.maximum(p, 1e-300)) + g))
