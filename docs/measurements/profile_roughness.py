"""The roughness of a study's settlement profile after jump step 1: the RMS of the second
difference of the centre line's settlement over 3-23 m (the transition), mm/m^2, and the largest
settlement and where. Usage: python3 profile_roughness.py STUDY_DIR [STUDY_DIR ...]
(README "Mesh convergence", the wedge's staircase)."""
import sys, csv, numpy as np
for d in sys.argv[1:]:
    rows=list(csv.DictReader(open(d+'/settlement/step-001.csv')))
    x=np.array([float(r['x_m']) for r in rows]); s=np.array([float(r['settlement_m']) for r in rows])*1e3
    m=(x>=3)&(x<=23)
    xs=x[m]; ss=s[m]; dx=np.diff(xs).mean()
    d2=(ss[2:]-2*ss[1:-1]+ss[:-2])/dx**2
    print(d, 'rough %.3f mm/m2'%np.sqrt(np.mean(d2**2)), 'max %.3f at %.2f'%(s.max(), x[s.argmax()]))
