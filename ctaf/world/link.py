"""The SubT testbed's packet link rule (osrf/subt ``subt_communication_model``).

For one packet of ``B`` bytes at received power ``P`` (dBm, after fading) over a
noise floor ``N`` (dBm), with QPSK modulation:

* ``BER = erfc(sqrt(p / n))`` where ``p``, ``n`` are ``P``, ``N`` in watts;
* the packet is dropped with probability ``1 - (1 - BER)^B``.

The fading is log-normal: ``P ~ Normal(mean, variance)`` in dBm. The testbed's
launch file sets ``<sigma>10</sigma>``, which its model uses as the *variance* of
the received power (``rf_power.variance``; it draws with ``sqrt(variance)``), so the
standard deviation is sqrt(10) = 3.16 dB.

ctaf decides a link deterministically: it exists when the mean received power
reaches the **50% delivery point**, the mean power at which the fading-averaged
delivery probability of one packet is one half (-84.33 dBm for 100 bytes over a
-90 dBm floor).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy import integrate, optimize, special

DELIVERY_POINT = 0.5


def bit_error_rate(rx_dbm: float, noise_floor_dbm: float) -> float:
    """QPSK bit error rate at a received power (no fading)."""
    return float(special.erfc(math.sqrt(10.0 ** ((rx_dbm - noise_floor_dbm) / 10.0))))


def packet_delivery(rx_dbm: float, noise_floor_dbm: float, packet_bytes: int) -> float:
    """Probability that one packet arrives at this received power (no fading)."""
    return (1.0 - bit_error_rate(rx_dbm, noise_floor_dbm)) ** packet_bytes


def delivery_probability(mean_dbm: float, noise_floor_dbm: float, packet_bytes: int,
                         fading_variance_db2: float) -> float:
    """Delivery probability of one packet, averaged over the log-normal fading."""
    if fading_variance_db2 == 0.0:
        return packet_delivery(mean_dbm, noise_floor_dbm, packet_bytes)
    sd = math.sqrt(fading_variance_db2)
    scale = 1.0 / (sd * math.sqrt(2.0 * math.pi))

    def integrand(p: float) -> float:  # the normal density of the fading, times delivery
        return scale * math.exp(-0.5 * ((p - mean_dbm) / sd) ** 2) \
            * packet_delivery(p, noise_floor_dbm, packet_bytes)

    lo, hi = mean_dbm - 12.0 * sd, mean_dbm + 12.0 * sd
    knee = float(np.clip(noise_floor_dbm, lo, hi))  # where (1-BER)^B turns over
    value = sum(integrate.quad(integrand, a, b, limit=200)[0] for a, b in ((lo, knee), (knee, hi))
                if b > a)
    return float(min(1.0, max(0.0, value)))


@lru_cache(maxsize=64)
def delivery_threshold_dbm(noise_floor_dbm: float, packet_bytes: int,
                           fading_variance_db2: float) -> float:
    """The mean received power (dBm) at which half of the packets arrive."""
    def gap(mean: float) -> float:
        return delivery_probability(mean, noise_floor_dbm, packet_bytes,
                                    fading_variance_db2) - DELIVERY_POINT
    span = 40.0 + 12.0 * math.sqrt(fading_variance_db2) + 10.0 * math.log10(packet_bytes)
    return float(optimize.brentq(gap, noise_floor_dbm - span, noise_floor_dbm + span,
                                 xtol=1e-6))
