"""agents.learning.sae_training: real pre-training and fine-tuning on small synthetic data."""

import numpy as np
import pytest
import torch

from agents.evaluators.sae import StackedSparseAutoencoder
from agents.learning.sae_training import (
    FinetuneConfig,
    PretrainConfig,
    class_weights,
    finetune,
    pretrain,
    roc_auc,
)

torch.set_num_threads(1)

INPUT_DIM = 128


def synthetic_problem(n: int, seed: int, input_dim: int = INPUT_DIM, positive_rate: float = 0.5):
    """Low-rank inputs with an offset/scale per feature; labels from a linear latent rule."""
    rng = np.random.default_rng(seed)
    latent = rng.normal(size=(n, 6))
    mixing = rng.normal(size=(6, input_dim))
    offset = rng.uniform(-5, 5, size=input_dim)
    scale = rng.uniform(0.1, 10, size=input_dim)
    features = (latent @ mixing + 0.3 * rng.normal(size=(n, input_dim))) * scale + offset
    margin = latent[:, 0] + 0.5 * latent[:, 1]
    labels = (margin > np.quantile(margin, 1 - positive_rate)).astype(np.uint8)
    return features.astype(np.float32), labels


def auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Probability that a random positive outscores a random negative (ties count half)."""
    pos, neg = scores[labels == 1], scores[labels == 0]
    diff = pos[:, None] - neg[None, :]
    return float((diff > 0).mean() + 0.5 * (diff == 0).mean())


def pretrained(lambda_sparse: float, features: np.ndarray, epochs: int = 12, max_samples=None):
    generator = torch.Generator().manual_seed(0)
    model = StackedSparseAutoencoder(INPUT_DIM, (32, 16), generator=generator)
    model.fit_normalisation(features)
    config = PretrainConfig(
        epochs=epochs,
        batch_size=64,
        learning_rate=3e-3,
        lambda_sparse=lambda_sparse,
        max_samples=max_samples,
    )
    return model, pretrain(model, features, config, generator)


def test_fit_normalisation_standardises_training_set():
    features, _ = synthetic_problem(500, seed=0)
    model = StackedSparseAutoencoder(INPUT_DIM, (8, 4))
    model.fit_normalisation(features)
    z = model.standardise(torch.from_numpy(features))
    np.testing.assert_allclose(z.mean(0).numpy(), 0, atol=1e-3)
    np.testing.assert_allclose(z.std(0, unbiased=False).numpy(), 1, atol=1e-3)


@pytest.mark.slow
def test_pretraining_reduces_reconstruction_error_of_both_layers():
    features, _ = synthetic_problem(600, seed=1)
    _, histories = pretrained(0.1, features, epochs=6, max_samples=400)  # a random subset
    assert len(histories) == 2
    for history in histories:
        assert len(history["reconstruction"]) == 6
        assert history["reconstruction"][-1] < 0.6 * history["reconstruction"][0]


@pytest.mark.slow
def test_sparsity_penalty_makes_codes_sparser():
    features, _ = synthetic_problem(600, seed=2)
    x = torch.from_numpy(features)
    codes = {}
    for lam in (0.0, 1.0):
        model, _ = pretrained(lam, features)
        with torch.inference_mode():
            codes[lam] = [model.encode(x, depth).numpy() for depth in (1, 2)]
    (dense_1, dense_2), (sparse_1, sparse_2) = codes[0.0], codes[1.0]
    assert np.abs(sparse_1).mean() < np.abs(dense_1).mean() - 0.01
    assert np.abs(sparse_2).mean() < 0.5 * np.abs(dense_2).mean()
    # The second layer's codes mostly switch off under the penalty.
    assert (sparse_2 < 0.05).mean() > (dense_2 < 0.05).mean() + 0.3


@pytest.mark.slow
def test_same_seed_gives_same_model_and_history():
    features, _ = synthetic_problem(300, seed=3)
    (model_a, hist_a), (model_b, hist_b) = (pretrained(0.1, features, epochs=2) for _ in "ab")
    assert hist_a == hist_b
    for a, b in zip(model_a.state_dict().values(), model_b.state_dict().values(), strict=True):
        assert torch.equal(a, b)


@pytest.mark.slow
def test_finetuning_separates_a_learnable_problem_with_imbalanced_labels():
    features, labels = synthetic_problem(1500, seed=4, positive_rate=0.25)
    model, _ = pretrained(0.1, features[:1000], epochs=4)
    generator = torch.Generator().manual_seed(1)
    config = FinetuneConfig(epochs=25, batch_size=64, learning_rate=3e-3)
    validation = (features[1000:], labels[1000:])
    history = finetune(model, features[:1000], labels[:1000], config, generator, validation)
    assert history["loss"][-1] < 0.5 * history["loss"][0]
    assert history["validation_loss"][-1] < history["validation_loss"][0]
    with torch.inference_mode():
        phi = model(torch.from_numpy(features[1000:])).numpy()
    assert auc(phi, labels[1000:]) > 0.95
    # Balanced weighting keeps the minority class predicted, not drowned by the majority.
    predicted = phi > 0
    assert 0.15 < predicted.mean() < 0.4


def test_class_weights_balance_the_classes():
    labels = torch.tensor([0, 0, 0, 1])
    weights = class_weights(labels)
    np.testing.assert_allclose(weights.numpy(), [4 / 6, 2.0], rtol=1e-6)
    counts = torch.bincount(labels)
    assert torch.isclose(weights[0] * counts[0], weights[1] * counts[1])
    with pytest.raises(ValueError, match="both classes"):
        class_weights(torch.zeros(5, dtype=torch.long))


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="hidden"):
        StackedSparseAutoencoder(INPUT_DIM, (32,))
    model = StackedSparseAutoencoder(INPUT_DIM, (8, 4))
    with pytest.raises(ValueError, match=r"shape \(N, 128\)"):
        model.fit_normalisation(np.zeros((4, 10), dtype=np.float32))
    features, labels = synthetic_problem(20, seed=5)
    generator = torch.Generator().manual_seed(0)
    with pytest.raises(ValueError, match="labels must have shape"):
        finetune(model, features, labels[:5], FinetuneConfig(epochs=1), generator)
    with pytest.raises(ValueError, match="lambda_sparse"):
        pretrain(model, features, PretrainConfig(epochs=1, lambda_sparse=-1), generator)


@pytest.mark.slow
def test_early_stopping_keeps_the_best_epoch_of_an_overfitting_model():
    # Labels that are noise for most records: the network memorises them, and its ranking
    # of records it does not fit on stops improving after the first epochs.
    features, labels = synthetic_problem(600, seed=7)
    rng = np.random.default_rng(0)
    labels = np.where(rng.random(len(labels)) < 0.6, rng.integers(0, 2, len(labels)), labels)
    labels = labels.astype(np.uint8)
    model, _ = pretrained(0.1, features[:400], epochs=2)
    config = FinetuneConfig(epochs=40, batch_size=32, learning_rate=1e-2, weight_decay=0.0,
                            patience=3)
    stop_on = (features[400:], labels[400:])
    history = finetune(model, features[:400], labels[:400], config,
                       torch.Generator().manual_seed(0), stop_on=stop_on)
    epochs = len(history["loss"])
    best = history["best_epoch"]
    assert epochs < 40 and epochs == best + 3  # stopped `patience` epochs after the best
    assert history["stop_auc"][best - 1] == max(history["stop_auc"])
    # The model holds the best epoch's weights, not the last epoch's.
    with torch.no_grad():
        scores = model(torch.from_numpy(features[400:])).numpy()
    assert roc_auc(scores, labels[400:]) == pytest.approx(max(history["stop_auc"]))
