"""The training losses in torch, the same formulas as detector/training (checked equal to the C++
in tests/parity/loss_parity_test.py): Laplace NLL (paper eq. 4), Laplace KL divergence (eq. 11)
and the focal loss."""

import torch


def laplace_nll(y, y_hat, b_hat):
    return torch.log(2 * b_hat) + (y - y_hat).abs() / b_hat


def laplace_kl(y, y_hat, b, b_hat):
    """KL(Laplace(y, b) || Laplace(y_hat, b_hat)). Where b = 0 the label is a point mass: the
    divergence is infinite but its gradients are the NLL's, so the NLL is used there."""
    error = (y - y_hat).abs()
    safe_b = torch.where(b > 0, b, torch.ones_like(b))
    kl = torch.log(b_hat / safe_b) + (safe_b * torch.exp(-error / safe_b) + error) / b_hat - 1
    return torch.where(b > 0, kl, laplace_nll(y, y_hat, b_hat))


def focal_loss(logits, target, gamma):
    """logits [N, C], target [N] class indices; per-sample -(1 - p_t)^gamma log p_t."""
    log_p = torch.log_softmax(logits, dim=1)
    log_pt = log_p.gather(1, target[:, None])[:, 0]
    return -((1 - log_pt.exp()) ** gamma) * log_pt
