"""A Mitsuba 3 BSDF plugin for ratbrdf models (``"type": "ratbrdf"``).

    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    import ratbrdf.mitsuba            # registers the plugin
    bsdf = mi.load_dict({"type": "ratbrdf", "filename": "tape.json", "channel": 0})

Properties: ``filename`` (a .json or .rbrdf model), ``channel`` (index of the
channel returned in all three colour components; ``-1`` returns the first
three channels of an RGB model as red, green and blue; default 0),
``sampling`` (``"ratbrdf"``, the default: the model's importance sampler;
``"cosine"``: cosine-hemisphere sampling, for comparison).

Conventions. Mitsuba's ``si.wi`` points to the previous vertex of the path
(the camera side) and the sampled ``wo`` to the next one (the light side),
both in the local frame with the normal ``+z``; its ``eval`` returns the BRDF
times the cosine of ``wo``. ratbrdf's light is Mitsuba's ``wo`` and its view
Mitsuba's ``wi``, so ``eval`` returns ``f_r(light = wo, view = wi) * wo.z``.
Sampling uses the model's sampler with Mitsuba's ``wi`` in the light's role
(a BRDF is reciprocal, so the density is close to the integrand), and the
weight is ``eval / pdf`` with that sampler's exact density, so the estimate
is unbiased whatever the fit's reciprocity. The plugin runs in the scalar
variants (``scalar_rgb``); each call evaluates one direction pair.
"""

import math

import mitsuba as mi
import numpy as np

from . import Model, Sampler


def _vec(v):
    return np.array([[v[0], v[1], v[2]]], dtype=np.float64)


class RatbrdfBSDF(mi.BSDF):
    """The Mitsuba BSDF of a ratbrdf model (see the module docs)."""

    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        self.filename = str(props["filename"])
        self.model = Model.load(self.filename)
        self.channel = int(props["channel"]) if "channel" in props else 0
        n = len(self.model.channels)
        if self.channel == -1 and n < 3:
            raise ValueError(f"{self.filename}: channel -1 needs an RGB model, this one has {n} channel(s)")
        if not -1 <= self.channel < n:
            raise ValueError(f"{self.filename}: channel {self.channel} does not exist: the model has {n}")
        self.sampling = str(props["sampling"]) if "sampling" in props else "ratbrdf"
        if self.sampling not in ("ratbrdf", "cosine"):
            raise ValueError(f"sampling must be 'ratbrdf' or 'cosine', got '{self.sampling}'")
        self.sampler = Sampler(self.model, channel=max(self.channel, 0)) if self.sampling == "ratbrdf" else None
        flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
        self.m_components = [flags]
        self.m_flags = flags

    # ratbrdf's value for Mitsuba's (wi, wo): f_r(light = wo, view = wi) * wo.z, per colour.
    def _value(self, wi, wo):
        if wi[2] <= 0 or wo[2] <= 0:
            return mi.Color3f(0.0)
        light, view = _vec(wo), _vec(wi)
        if self.channel == -1:
            f = self.model.eval_channels(light, view)[0, :3]
            return mi.Color3f(*(max(float(c), 0.0) * wo[2] for c in f))
        f = max(float(self.model.eval(light, view, channel=self.channel)[0]), 0.0)
        return mi.Color3f(f * wo[2])

    def _pdf(self, wi, wo):
        if wi[2] <= 0 or wo[2] <= 0:
            return 0.0
        if self.sampler is None:
            return wo[2] / math.pi
        return float(self.sampler.pdf(_vec(wi), _vec(wo))[0])

    def sample(self, ctx, si, sample1, sample2, active=True):
        bs = mi.BSDFSample3f()
        wi = si.wi
        if wi[2] <= 0:
            return bs, mi.Color3f(0.0)
        if self.sampler is None:
            wo = mi.warp.square_to_cosine_hemisphere(sample2)
        else:
            u = np.array([[min(float(sample2[0]), 1 - 2**-53), min(float(sample2[1]), 1 - 2**-53)]])
            d, _, _ = self.sampler.sample(_vec(wi), u)
            wo = mi.Vector3f(float(d[0, 0]), float(d[0, 1]), float(d[0, 2]))
        pdf = self._pdf(wi, wo)
        if not pdf > 0:
            return bs, mi.Color3f(0.0)
        bs.wo = wo
        bs.pdf = pdf
        bs.eta = 1.0
        bs.sampled_type = int(mi.BSDFFlags.GlossyReflection)
        bs.sampled_component = 0
        return bs, self._value(wi, wo) / pdf

    def eval(self, ctx, si, wo, active=True):
        return self._value(si.wi, wo)

    def pdf(self, ctx, si, wo, active=True):
        return self._pdf(si.wi, wo)

    def eval_pdf(self, ctx, si, wo, active=True):
        return self._value(si.wi, wo), self._pdf(si.wi, wo)

    def traverse(self, callback):
        pass

    def to_string(self):
        return f"RatbrdfBSDF[filename={self.filename}, channel={self.channel}, sampling={self.sampling}]"


mi.register_bsdf("ratbrdf", lambda props: RatbrdfBSDF(props))
