#!/usr/bin/env python3
"""Compare OpenSim 4.6's default Millard 2012 muscle curves (vasti_r of gait10dof18musc) with
De Groote-Fregly 2016's, which Sinew uses for Millard2012EquilibriumMuscle (issue 16; the
figures are in docs/validation.md and the importer's note). Prints only; writes nothing.

Usage:  python3 tools/golden/compare_millard_curves.py   (reads ../shared/data/opensim/models)
"""
import os
import opensim as o, numpy as np, math
o.Logger.removeFileSink(); o.Logger.setLevelString("warn")
B=[[0.8150671134243542,1.055033428970575,0.162384573599574,0.063303448465465],[0.433004984392647,0.71677541339776,-0.029947116970696,0.200356847296188],[0.1,1.0,0.353553390593274,0.0]]
def dg_fl(l): return sum(b1*math.exp(-0.5*((l-b2)/(b3+b4*l))**2) for b1,b2,b3,b4 in B)
D=[-0.3211346127989808,-8.149,-0.374,0.8825327733249912]
def dg_fv(v):
    s=D[1]*v+D[2]; return max(0.0, D[0]*math.log(s+math.sqrt(s*s+1))+D[3])
def dg_pe(l):
    off=math.exp(4*(0.2-1)/0.6); return (math.exp(4*(l-1)/0.6)-off)/(math.exp(4)-off)
m=o.Model(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared", "data", "opensim", "models", "gait10dof18musc.osim"))
mus=o.Millard2012EquilibriumMuscle.safeDownCast(m.getMuscles().get("vasti_r"))
fl=mus.getActiveForceLengthCurve(); fv=mus.getForceVelocityCurve(); pe=mus.getFiberForceLengthCurve()
L=np.linspace(0.5,1.6,111); V=np.linspace(-1,1,201)
d_fl=[abs(fl.calcValue(x)-dg_fl(x)) for x in L]; d_fv=[abs(fv.calcValue(v)-dg_fv(v)) for v in V]
d_pe=[abs(pe.calcValue(x)-dg_pe(x)) for x in np.linspace(1.0,1.6,61)]
print("active f-l max |Millard - DeGroote| over l in [0.5,1.6]: %.3f at %.2f" % (max(d_fl), L[int(np.argmax(d_fl))]))
print("f-v max over v in [-1,1] (v/vmax, shortening negative): %.3f at %.2f" % (max(d_fv), V[int(np.argmax(d_fv))]))
print("passive max over [1,1.6]: %.3f" % max(d_pe))
print("fv(-0.5) millard %.3f dg %.3f; fv(0.5) millard %.3f dg %.3f" % (fv.calcValue(-0.5), dg_fv(-0.5), fv.calcValue(0.5), dg_fv(0.5)))
print("fl(0.7) %.3f %.3f fl(1.3) %.3f %.3f" % (fl.calcValue(0.7), dg_fl(0.7), fl.calcValue(1.3), dg_fl(1.3)))
