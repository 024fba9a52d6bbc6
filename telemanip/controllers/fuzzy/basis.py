"""Normalised Gaussian fuzzy basis functions (paper eq. 38/41).

For inputs x = (x_1, ..., x_d) with Gaussian terms mu_{i,k}(x_i) on each input, the
basis has one function per combination of terms (one per rule of a product-AND
rule base with singleton consequents):

    xi_l(x) = prod_i mu_{i,k_i(l)}(x_i) / sum_l' prod_i mu_{i,k_i(l')}(x_i)

so that sum_l xi_l = 1 (a constant is represented exactly) and a fuzzy system with
singleton consequents theta reads F(x) = theta^T xi(x), linear in theta: what an
adaptive law can learn.

Evaluation is batched over *channels* (the six joints): each channel has its own
centres and widths.
"""

from collections.abc import Sequence

import numpy as np

from telemanip.errors import ConfigurationError


def symmetric_centres(scale: float, ratio: float, count: int) -> np.ndarray:
    """Centres 0, +-scale, +-scale*ratio, ..., ``count`` on each side (geometric spacing).

    Args:
        scale: innermost non-zero centre.
        ratio: growth factor between neighbouring centres (> 1).
        count: centres on each side of zero.
    """
    if not (scale > 0.0 and ratio > 1.0 and count >= 1):
        raise ConfigurationError(f"centres need scale > 0, ratio > 1, count >= 1; got {scale!r}, {ratio!r}, {count!r}")
    side = scale * ratio ** np.arange(count)
    return np.concatenate([-side[::-1], [0.0], side])


def widths_from_spacing(centres: np.ndarray, overlap: float = 0.6) -> np.ndarray:
    """Gaussian sigmas equal to ``overlap`` times the distance to the nearer neighbour."""
    gaps = np.diff(centres, axis=-1)
    left = np.concatenate([gaps[..., :1], gaps], axis=-1)
    right = np.concatenate([gaps, gaps[..., -1:]], axis=-1)
    return overlap * np.minimum(left, right)


class NormalisedGaussianBasis:
    """xi(x) per channel: product of Gaussian terms over the inputs, normalised to sum 1.

    Args:
        centres: per input, an array (channels, terms_i) of Gaussian centres.
        sigmas: per input, the matching widths (> 0), same shapes.

    Raises:
        ConfigurationError: mismatched shapes or non-positive widths.
    """

    def __init__(self, centres: Sequence[np.ndarray], sigmas: Sequence[np.ndarray]) -> None:
        self.centres = [np.atleast_2d(np.asarray(c, float)) for c in centres]
        self.sigmas = [np.atleast_2d(np.asarray(s, float)) for s in sigmas]
        if not self.centres or len(self.centres) != len(self.sigmas):
            raise ConfigurationError(
                f"need one centre array and one sigma array per input, got {len(centres)} and {len(sigmas)}"
            )
        channels = self.centres[0].shape[0]
        for i, (c, s) in enumerate(zip(self.centres, self.sigmas, strict=True)):
            if c.shape != s.shape or c.shape[0] != channels:
                raise ConfigurationError(
                    f"input {i}: centres {c.shape} and sigmas {s.shape} must match, {channels} channels"
                )
            if not np.all(np.isfinite(s) & (s > 0.0)):
                raise ConfigurationError(f"input {i}: sigmas must be positive and finite, got {s.min()!r}")
        self.channels = channels
        self.size = int(np.prod([c.shape[1] for c in self.centres]))
        self._inv_two_var = [0.5 / s**2 for s in self.sigmas]

    def __call__(self, *inputs: np.ndarray) -> np.ndarray:
        """xi for one crisp value per channel and input: shape (channels, size).

        Args:
            *inputs: one (channels,) array per input.
        """
        if len(inputs) != len(self.centres):
            raise ConfigurationError(f"expected {len(self.centres)} inputs, got {len(inputs)}")
        product = None
        for x, c, k in zip(inputs, self.centres, self._inv_two_var, strict=True):
            d = np.asarray(x, float)[:, None] - c
            # subtract the channel's smallest exponent: normalisation cancels it, and far
            # from every centre the basis stays finite instead of 0/0
            exponent = d * d * k
            exponent -= np.minimum.reduce(exponent, axis=1, keepdims=True)
            grade = np.exp(-exponent)
            product = grade if product is None else (product[:, :, None] * grade[:, None, :]).reshape(self.channels, -1)
        return product / sum_of_terms(product)[:, None]


def normalised_gaussian_terms(x: np.ndarray, centres: np.ndarray, inv_two_var: np.ndarray) -> np.ndarray:
    """xi(x) of a one-input normalised Gaussian basis per channel, terms first: (terms, *x.shape).

    The terms run along the first axis, so every elementwise operation on weights of that
    shape runs long inner loops over the channels (and a batch's trials), and the sum over
    the terms adds them one after another from the first, for (6,) and (6, N) inputs alike.

    Args:
        x: (6,) or (6, N) inputs, one per channel (and trial).
        centres: (terms, 6) Gaussian centres per channel, or (terms, 6, 1) for (6, N) inputs.
        inv_two_var: 1 / (2 sigma^2), the shape of ``centres``.
    """
    d = x - centres
    exponent = d * d * inv_two_var
    # the smallest exponent cancels in the normalisation; subtracting it keeps far inputs finite
    exponent -= exponent.min(axis=0)
    grade = np.exp(-exponent)
    return grade / grade.sum(axis=0)


def sum_of_terms(values: np.ndarray) -> np.ndarray:
    """Per channel, the sum of a (channels, terms) array's terms, added one after another from the first.

    numpy sums along a contiguous axis pairwise, in another order than along an outer axis,
    where the batched laws keep their terms ((terms, 6, N) arrays): summed in that same order,
    a single run and its trial in a batch agree to the last bit (the ascending order costs a
    copy of the 6 x 11 array: 2.1 against 1.7 us for the pairwise sum, measured on a loaded
    machine; the adaptive law sums twice a step).
    """
    return np.add.reduce(np.ascontiguousarray(values.T), axis=0)
