"""Training the stacked sparse auto-encoder
(:class:`agents.evaluators.sae.StackedSparseAutoencoder`).

Training follows the paper:

1. Greedy layer-wise pre-training. Each hidden layer is the encoder of a sparse
   auto-encoder trained on the previous layer's output (layer 1 on standardised inputs)
   to minimise ``||W'a + b' - x||^2 + lambda * sum_j |a_j|`` (eqs. 4-5). Eq. 3 writes the
   code as ``a = Wx + b``; we use ``a = g(Wx + b)``, the activation the same layer has in
   the evaluation network (eq. 6), so the pre-trained weights are the ones fine-tuned.
   Both terms are averaged over their dimensions (inputs, code units) so ``lambda``
   means the same for a 4,032-input layer and a 64-input one.
2. Fine-tuning of the whole stack plus the output unit with binary cross-entropy,
   class-balanced when the labels are imbalanced, with decoupled weight decay.

Every training function takes an explicit ``torch.Generator`` (initialisation and
shuffling) and returns per-epoch histories.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from agents.evaluators.sae import StackedSparseAutoencoder, as_tensor, init_linear
from agents.learning.metrics import roc_auc
from agents.learning.trainer import EarlyStopping


@dataclass(frozen=True)
class PretrainConfig:
    """Settings of the greedy layer-wise sparse auto-encoder pre-training.

    Attributes:
        epochs: Passes over the data for each layer.
        batch_size: Mini-batch size.
        learning_rate: Adam step size.
        lambda_sparse: Weight of the L1 code penalty (eq. 5), relative to the per-element
            reconstruction error.
        max_samples: Pre-train on a random subset of at most this many rows (``None``:
            all). Unsupervised features saturate long before 100k patches, and layer 1's
            4,032-wide decoder makes pre-training the costliest step.
    """

    epochs: int = 8
    batch_size: int = 256
    learning_rate: float = 1e-3
    lambda_sparse: float = 0.1
    max_samples: int | None = 20000


@dataclass(frozen=True)
class FinetuneConfig:
    """Settings of the supervised fine-tuning of the whole stack (eq. 6).

    Attributes:
        epochs: Passes over the training data.
        batch_size: Mini-batch size.
        learning_rate: AdamW step size.
        weight_decay: Decoupled weight decay on weight matrices (not biases).
        balance_classes: Weight each class by ``N / (2 N_class)`` so both count equally.
    """

    epochs: int = 20
    batch_size: int = 256
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    balance_classes: bool = True
    patience: int = 3
    """With a ``stop_on`` split: stop after this many epochs without a better ROC AUC
    there, and keep the best epoch's weights."""
    max_minutes: float | None = None
    """Stop after the epoch that passes this much fine-tuning time (None: no limit); with a
    ``stop_on`` split the best epoch so far is kept, as when stopping early."""


def _check_positive(config) -> None:
    for name in ("epochs", "batch_size", "learning_rate"):
        if getattr(config, name) <= 0:
            raise ValueError(f"{type(config).__name__}.{name} must be positive")


def _batches(n: int, batch_size: int, generator: torch.Generator):
    """Shuffled index batches covering ``range(n)`` once."""
    order = torch.randperm(n, generator=generator)
    return order.split(batch_size)


def pretrain_layer(
    encoder: nn.Linear,
    inputs: torch.Tensor,
    config: PretrainConfig,
    generator: torch.Generator,
    transform=None,
    progress: bool = False,
    description: str = "pretrain",
) -> dict[str, list[float]]:
    """Train ``encoder`` as a sparse auto-encoder on ``inputs`` (eqs. 4-5).

    Args:
        encoder: The hidden layer to train (updated in place).
        inputs: Training rows, shape ``(N, encoder.in_features)``.
        config: Epochs, batch size, learning rate, ``lambda_sparse``.
        generator: Source of the decoder's initial weights and the batch order.
        transform: Applied to each batch before encoding (e.g. standardisation), so large
            float16 inputs need not be converted in full.
        progress: Show a tqdm bar over epochs.
        description: Label of the progress bar.

    Returns:
        Per-epoch means of ``reconstruction`` (squared error per input element),
        ``sparsity`` (mean |a|) and ``loss`` (the minimised objective).
    """
    _check_positive(config)
    if config.lambda_sparse < 0:
        raise ValueError("PretrainConfig.lambda_sparse must be >= 0")
    if inputs.ndim != 2 or inputs.shape[1] != encoder.in_features:
        raise ValueError(
            f"pretraining inputs must have shape (N, {encoder.in_features}), "
            f"got {tuple(inputs.shape)}"
        )
    transform = transform or (lambda batch: batch.to(torch.float32))
    decoder = nn.Linear(encoder.out_features, encoder.in_features)
    init_linear(decoder, generator)
    optimiser = torch.optim.Adam(
        [*encoder.parameters(), *decoder.parameters()], lr=config.learning_rate
    )
    history: dict[str, list[float]] = {"reconstruction": [], "sparsity": [], "loss": []}
    for _ in tqdm(range(config.epochs), desc=description, disable=not progress, leave=False):
        sums = torch.zeros(3, dtype=torch.float64)
        for index in _batches(inputs.shape[0], config.batch_size, generator):
            x = transform(inputs[index])
            code = torch.sigmoid(encoder(x))
            reconstruction = ((decoder(code) - x) ** 2).mean()
            sparsity = code.abs().mean()
            loss = reconstruction + config.lambda_sparse * sparsity
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            sums += len(index) * torch.stack([reconstruction, sparsity, loss]).detach().double()
        for key, value in zip(history, (sums / inputs.shape[0]).tolist(), strict=True):
            history[key].append(value)
    return history


@torch.inference_mode()
def _codes(layer: nn.Linear, inputs: torch.Tensor, transform, chunk_size: int = 8192):
    """Sigmoid codes of ``inputs`` through ``layer``, computed in chunks."""
    return torch.cat(
        [
            torch.sigmoid(layer(transform(inputs[start : start + chunk_size])))
            for start in range(0, inputs.shape[0], chunk_size)
        ]
    )


def pretrain(
    model: StackedSparseAutoencoder,
    features,
    config: PretrainConfig,
    generator: torch.Generator,
    progress: bool = False,
) -> list[dict[str, list[float]]]:
    """Greedy layer-wise pre-training of both hidden layers of ``model``.

    Layer 1 learns to reconstruct the standardised features, layer 2 layer 1's codes, both
    on the same random subset of at most ``config.max_samples`` rows.
    ``model``'s normalisation must already be set (:meth:`~StackedSparseAutoencoder.
    fit_normalisation`).

    Returns:
        One history per layer, as returned by :func:`pretrain_layer`.
    """
    inputs = as_tensor(features)
    model._check_features(inputs)
    if config.max_samples is not None:
        if config.max_samples <= 0:
            raise ValueError("PretrainConfig.max_samples must be positive or None")
        if inputs.shape[0] > config.max_samples:
            subset = torch.randperm(inputs.shape[0], generator=generator)[: config.max_samples]
            inputs = inputs[subset.sort().values]
    histories = []
    transform = model.standardise
    for depth, layer in enumerate(model.encoders, start=1):
        histories.append(
            pretrain_layer(
                layer,
                inputs,
                config,
                generator,
                transform,
                progress,
                description=f"pretrain layer {depth}",
            )
        )
        if depth < len(model.encoders):
            inputs = _codes(layer, inputs, transform)
            transform = None
    return histories


def class_weights(labels: torch.Tensor) -> torch.Tensor:
    """Per-class weights ``N / (2 N_class)`` (both 1 when balanced); shape ``(2,)``."""
    counts = torch.bincount(labels.long(), minlength=2).double()
    if (counts == 0).any():
        raise ValueError(f"labels must contain both classes, got counts {counts.tolist()}")
    return (counts.sum() / (2 * counts)).float()


def mean_bce(model: StackedSparseAutoencoder, features, labels, class_weight=None,
             chunk_size: int = 8192) -> float:
    """Mean binary cross-entropy of ``model`` on ``(features, labels)``, unweighted or with
    ``class_weight[label]`` per record (as the training loss weighs them)."""
    features, labels = as_tensor(features), as_tensor(labels)
    total, weight = 0.0, 0.0
    with torch.no_grad():
        for start in range(0, features.shape[0], chunk_size):
            phi = model(features[start : start + chunk_size])
            target = labels[start : start + chunk_size]
            w = (torch.ones(len(target)) if class_weight is None
                 else class_weight[target.long()])
            total += nn.functional.binary_cross_entropy_with_logits(
                phi, target.float(), weight=w, reduction="sum").item()
            weight += float(w.sum())
    return total / weight


def finetune(
    model: StackedSparseAutoencoder,
    features,
    labels,
    config: FinetuneConfig,
    generator: torch.Generator,
    validation: tuple | None = None,
    progress: bool = False,
    stop_on: tuple | None = None,
) -> dict[str, list[float]]:
    """Fine-tune the whole stack and the output unit with binary cross-entropy (eq. 6).

    Args:
        model: Pre-trained (or freshly initialised) model, updated in place.
        features: Training inputs ``(N, input_dim)`` (numpy or torch, any float dtype).
        labels: 0/1 labels ``(N,)``; both classes must be present.
        config: Epochs, batch size, learning rate, weight decay, class balancing.
        generator: Source of the batch order.
        validation: Optional ``(features, labels)`` whose unweighted BCE is recorded per
            epoch (for curves only; it never steers training).
        progress: Show a tqdm bar over epochs.
        stop_on: Optional ``(features, labels)`` of records kept out of training (scenes of
            the training split): early stopping on its ROC AUC, the best epoch's weights
            kept (:attr:`FinetuneConfig.patience`). AUC, not the loss: a search ranks
            candidates by score, and the loss of the bigger network rises within a few
            epochs (overconfidence) while its ranking still improves.

    Returns:
        ``loss`` (weighted training BCE per epoch, averaged over batches as trained),
        ``validation_loss`` when ``validation`` is given, ``stop_auc`` and
        ``best_epoch`` (1-based) when ``stop_on`` is.
    """
    _check_positive(config)
    features, labels = as_tensor(features), as_tensor(labels)
    model._check_features(features)
    if labels.shape != (features.shape[0],):
        raise ValueError(
            f"labels must have shape ({features.shape[0]},), got {tuple(labels.shape)}"
        )
    if not torch.isin(labels, torch.tensor([0, 1], dtype=labels.dtype)).all():
        raise ValueError("labels must be 0 or 1")
    weights = class_weights(labels) if config.balance_classes else torch.ones(2)
    decay = [p for name, p in model.named_parameters() if name.endswith("weight")]
    no_decay = [p for name, p in model.named_parameters() if not name.endswith("weight")]
    optimiser = torch.optim.AdamW(
        [
            {"params": decay, "weight_decay": config.weight_decay},
            {"params": no_decay, "weight_decay": 0.0},
        ],
        lr=config.learning_rate,
    )
    history: dict[str, list[float]] = {"loss": []}
    if validation is not None:
        history["validation_loss"] = []
    if stop_on is not None:
        history["stop_auc"] = []
        stop_features, stop_labels = as_tensor(stop_on[0]), np.asarray(stop_on[1])
    stopping = EarlyStopping(config.patience, config.max_minutes)
    for epoch in tqdm(range(config.epochs), desc="fine-tune", disable=not progress,
                      leave=False):
        model.train()
        total = 0.0
        for index in _batches(features.shape[0], config.batch_size, generator):
            target = labels[index].long()
            loss = nn.functional.binary_cross_entropy_with_logits(
                model(features[index]), target.float(), weight=weights[target]
            )
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            total += loss.item() * len(index)
        history["loss"].append(total / features.shape[0])
        model.eval()
        if validation is not None:
            history["validation_loss"].append(mean_bce(model, *validation))
        auc = None
        if stop_on is not None:
            with torch.no_grad():
                auc = roc_auc(model(stop_features).numpy(), stop_labels)
            history["stop_auc"].append(auc)
        stop = stopping.after_epoch(epoch + 1, auc, model)
        if stopping.best_epoch is not None:
            history["best_epoch"] = stopping.best_epoch
        if stopping.stopped_by_time:
            history["stopped_by_time"] = True
        if stop:
            break
    if stop_on is not None and stopping.best_state is not None:
        model.load_state_dict(stopping.best_state)
    return history
