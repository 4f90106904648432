//! The proptest strategies: sequences of calls, mostly valid, with every kind of wrong argument
//! mixed in at low weight.

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::select;

use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmu::generated::{LOG_CATEGORIES, N_VARS, VARIABLES};
use ev_propulsion::fmu::params::SHIPPED_FILES;
use ev_propulsion::fmu::table::{Causality, VarType};

use super::ops::*;
use super::reference::{index, start_value};
use super::HUGE_STEP;

pub fn indices(ty: VarType) -> Vec<usize> {
    (0..N_VARS).filter(|&i| VARIABLES[i].ty == ty).collect()
}

/// A value reference of type `ty`: mostly a known one (inputs favoured), sometimes unknown.
pub fn vr_strategy(ty: VarType) -> impl Strategy<Value = (u32, Option<usize>)> {
    let all = indices(ty);
    let inputs: Vec<usize> = all.iter().copied().filter(|&i| VARIABLES[i].causality == Causality::Input).collect();
    let inputs = if inputs.is_empty() { all.clone() } else { inputs };
    let known = move |v: Vec<usize>| select(v).prop_map(|i| (VARIABLES[i].vr, Some(i)));
    let n = all.len() as u32;
    prop_oneof![
        6 => known(all),
        4 => known(inputs),
        1 => prop_oneof![Just(n), Just(999), Just(u32::MAX), any::<u32>()].prop_map(move |vr| (vr, index(ty, vr))),
    ]
}

pub fn real_value(i: Option<usize>) -> BoxedStrategy<f64> {
    let odd = select(vec![
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e308,
        -1e308,
        f64::MAX,
        1e6,
        1.5,
        -1.0,
        0.0,
        -0.0,
        5e-324,
    ]);
    let Some(i) = i else { return prop_oneof![odd, any::<f64>()].boxed() };
    let info = &VARIABLES[i];
    let (lo, hi) = (info.min.unwrap_or(-1e4), info.max.unwrap_or(1e4));
    let start = start_value(&ev_propulsion::fmu::start_values(), i).unwrap_or(0.0);
    prop_oneof![
        6 => (0.0..=1.0f64).prop_map(move |u| lo + u * (hi - lo)),
        3 => Just(start),
        1 => Just(lo),
        1 => Just(hi),
        1 => Just(hi + 1.0 + hi.abs()),
        1 => Just(lo - 1.0 - lo.abs()),
        2 => odd,
        1 => any::<f64>(),
    ]
    .boxed()
}

pub fn int_value(i: Option<usize>) -> BoxedStrategy<i32> {
    let odd = select(vec![i32::MIN, i32::MAX, -1, 0, 4, 7, 1002]);
    let Some(i) = i else { return prop_oneof![odd, any::<i32>()].boxed() };
    let info = &VARIABLES[i];
    let (lo, hi) = (info.min.unwrap_or(-10.0) as i32, info.max.unwrap_or(10.0) as i32);
    let start = start_value(&ev_propulsion::fmu::start_values(), i).unwrap_or(0.0) as i32;
    prop_oneof![6 => lo..=hi, 2 => Just(start), 1 => Just(lo - 1), 1 => Just(hi + 1), 1 => odd, 1 => any::<i32>()]
        .boxed()
}

pub fn pairs<T: std::fmt::Debug + 'static>(
    ty: VarType,
    value: impl Fn(Option<usize>) -> BoxedStrategy<T> + Clone + 'static,
) -> impl Strategy<Value = Vec<(u32, T)>> {
    let pair = vr_strategy(ty).prop_flat_map(move |(vr, i)| (Just(vr), value(i))).boxed();
    prop_oneof![12 => vec(pair.clone(), 0..6), 1 => vec(pair, 60..200)]
}

pub fn ptrs() -> impl Strategy<Value = Ptrs> {
    prop_oneof![20 => Just(Ptrs::Valid), 1 => Just(Ptrs::NullVr), 1 => Just(Ptrs::NullValue), 1 => Just(Ptrs::ZeroNull)]
}

pub fn get_strategy() -> impl Strategy<Value = Op> {
    let ty =
        select(vec![VarType::Real, VarType::Real, VarType::Real, VarType::Integer, VarType::Boolean, VarType::String]);
    (ty, ptrs()).prop_flat_map(|(ty, p)| {
        let all: Vec<u32> = indices(ty).iter().map(|&i| VARIABLES[i].vr).collect();
        let vrs = prop_oneof![
            8 => vec(vr_strategy(ty).prop_map(|(vr, _)| vr), 0..8),
            2 => Just(all),
            1 => vec(vr_strategy(ty).prop_map(|(vr, _)| vr), 60..300),
        ];
        vrs.prop_map(move |vrs| Op::Get { ty, vrs, ptrs: p })
    })
}

pub fn str_strategy() -> impl Strategy<Value = Str> {
    let shipped: Vec<&'static str> = SHIPPED_FILES.iter().map(|(n, _)| *n).collect();
    prop_oneof![
        6 => select(shipped.clone()).prop_map(Str::Shipped),
        1 => select(shipped).prop_map(Str::RepoAbs),
        3 => select(vec!["nope.toml", "../params/rwd.toml", "sub/rwd.toml", "", "/nonexistent/x.toml", "/tmp", "rwd.toml\\"])
            .prop_map(Str::Bad),
        1 => Just(Str::NotParams),
        1 => Just(Str::NotUtf8),
        1 => Just(Str::Long),
        1 => Just(Str::Null),
    ]
}

pub fn inst_strategy() -> impl Strategy<Value = Inst> {
    let name = prop_oneof![8 => Just(Name::Plain), 1 => Just(Name::Null), 1 => Just(Name::Empty), 1 => Just(Name::Long), 1 => Just(Name::NotUtf8)];
    let ty = prop_oneof![12 => Just(FMI2_CO_SIMULATION), 1 => Just(FMI2_MODEL_EXCHANGE), 1 => Just(2u32), 1 => Just(u32::MAX)];
    let guid = prop_oneof![12 => Just(Guid::Right), 1 => Just(Guid::Null), 1 => Just(Guid::Empty), 1 => Just(Guid::Other), 1 => Just(Guid::NoBraces)];
    let res = prop_oneof![
        3 => Just(Res::Null),
        4 => Just(Res::Repo),
        1 => Just(Res::RepoEncoded),
        1 => Just(Res::Http),
        1 => Just(Res::Garbage),
        1 => Just(Res::Missing)
    ];
    let funcs = prop_oneof![14 => Just(Funcs::Full), 1 => Just(Funcs::NoLogger), 1 => Just(Funcs::NoMemory), 1 => Just(Funcs::Null)];
    let flag = prop_oneof![4 => Just(0), 4 => Just(1), 1 => any::<i32>()];
    (name, ty, guid, res, funcs, flag.clone(), flag).prop_map(
        |(name, fmu_type, guid, res, funcs, visible, logging_on)| Inst {
            name,
            fmu_type,
            guid,
            res,
            funcs,
            visible,
            logging_on,
        },
    )
}

pub fn step_size() -> impl Strategy<Value = f64> {
    prop_oneof![
        12 => select(vec![1e-4, 1e-3, 1e-3, 1e-3, 2.5e-3, 0.01, 0.0123, 0.05, 0.2, 1.0]),
        1 => 1e-6..0.1f64,
        2 => select(vec![0.0, -0.0, -1e-3, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MIN, 1e-300, 5e-324]),
        1 => select(vec![HUGE_STEP, 1e300, f64::MAX]),
    ]
}

pub fn time_arg() -> impl Strategy<Value = Time> {
    prop_oneof![
        12 => Just(Time::Now),
        1 => select(vec![5e-7, -5e-7, 1e-9]).prop_map(Time::Off),
        2 => select(vec![2e-6, -2e-6, 1e-3, -1e-3, 1.0, -1.0, 1e6]).prop_map(Time::Off),
        1 => select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -1.0, 1e300]).prop_map(Time::Abs),
        1 => any::<f64>().prop_map(Time::Abs),
    ]
}

pub fn cat_strategy() -> impl Strategy<Value = Option<String>> {
    let known: Vec<String> = LOG_CATEGORIES.iter().map(|s| s.to_string()).collect();
    prop_oneof![
        8 => select(known).prop_map(Some),
        1 => select(vec!["logAll".to_owned(), "".to_owned(), "LOGCALLS".to_owned(), "logCalls ".to_owned()]).prop_map(Some),
        1 => Just(None),
    ]
}

pub fn op_strategy() -> impl Strategy<Value = Op> {
    let setup = (
        any::<bool>(),
        prop_oneof![Just(1e-6), Just(f64::NAN), Just(-1.0)],
        prop_oneof![
            8 => select(vec![0.0, 0.0, 2.5, -10.0, 1234.5, 1e6]),
            1 => select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300]),
        ],
        any::<bool>(),
        prop_oneof![select(vec![10.0, 1e9, 0.0, -20.0, f64::NAN, f64::INFINITY])],
    )
        .prop_map(|(tol_defined, tol, start, stop_defined, stop)| Op::Setup {
            tol_defined,
            tol,
            start,
            stop_defined,
            stop,
        });
    let lifecycle = prop_oneof![
        3 => setup,
        4 => Just(Op::EnterInit),
        4 => Just(Op::ExitInit),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
    ];
    let sets = prop_oneof![
        8 => (pairs(VarType::Real, real_value), ptrs()).prop_map(|(vals, ptrs)| Op::SetReal { vals, ptrs }),
        2 => (pairs(VarType::Integer, int_value), ptrs()).prop_map(|(vals, ptrs)| Op::SetInteger { vals, ptrs }),
        2 => (pairs(VarType::Boolean, |_| prop_oneof![4 => 0..=1i32, 1 => any::<i32>()].boxed()), ptrs())
            .prop_map(|(vals, ptrs)| Op::SetBoolean { vals, ptrs }),
        1 => (vec((prop_oneof![8 => Just(0u32), 1 => Just(1u32), 1 => any::<u32>()], str_strategy()), 0..3), ptrs())
            .prop_map(|(vals, ptrs)| Op::SetString { vals, ptrs }),
    ];
    let step = (time_arg(), step_size(), prop_oneof![Just(0), Just(1), any::<i32>()])
        .prop_map(|(t, h, no_prior)| Op::DoStep { t, h, no_prior });
    let status = (
        0..5u8,
        prop_oneof![4 => 0..4u32, 1 => Just(4u32), 1 => Just(99u32), 1 => Just(u32::MAX)],
        prop::bool::weighted(0.1),
    )
        .prop_map(|(func, kind, null_value)| Op::Status { func, kind, null_value });
    let logging = (any::<bool>(), vec(cat_strategy(), 0..4), prop::bool::weighted(0.1))
        .prop_map(|(on, cats, null_array)| Op::SetDebugLogging { on, cats, null_array });
    let idx = prop_oneof![8 => any::<usize>().prop_map(Some), 1 => Just(None)];
    let state = prop_oneof![
        3 => (prop_oneof![3 => Just(None), 1 => any::<usize>().prop_map(Some)], prop::bool::weighted(0.1))
            .prop_map(|(reuse, null_out)| Op::GetState { reuse, null_out }),
        3 => idx.clone().prop_map(|k| Op::SetState { k }),
        2 => (idx.clone(), prop::bool::weighted(0.1)).prop_map(|(k, null_arg)| Op::FreeState { k, null_arg }),
        2 => (idx.clone(), prop::bool::weighted(0.1)).prop_map(|(k, null_out)| Op::StateSize { k, null_out }),
        2 => (
            idx,
            prop_oneof![
                6 => Just(Size::Exact),
                1 => any::<usize>().prop_map(|d| Size::Less(d % 1000)),
                1 => (0..64usize).prop_map(Size::More),
                1 => Just(Size::Zero),
                1 => Just(Size::NullBuffer)
            ]
        )
            .prop_map(|(k, size)| Op::Serialize { k, size }),
        3 => (
            prop_oneof![
                4 => any::<usize>().prop_map(Bytes::Exact),
                1 => (any::<usize>(), any::<usize>()).prop_map(|(j, n)| Bytes::Truncated(j, n)),
                2 => (any::<usize>(), any::<usize>(), any::<u8>()).prop_map(|(j, at, x)| Bytes::Flipped(j, at, x)),
                1 => (any::<usize>(), vec(any::<u8>(), 1..16)).prop_map(|(j, t)| Bytes::Extended(j, t)),
                1 => vec(any::<u8>(), 0..300).prop_map(Bytes::Random),
                1 => prop_oneof![Just(0usize), Just(16usize)].prop_map(Bytes::Null),
            ],
            prop::bool::weighted(0.1)
        )
            .prop_map(|(bytes, null_out)| Op::Deserialize { bytes, null_out }),
    ];
    let misc = prop_oneof![
        1 => Just(Op::CancelStep),
        2 => (0..3u8, 0..4usize, any::<bool>()).prop_map(|(func, n, null_arrays)| Op::Unsupported { func, n, null_arrays }),
        3 => inst_strategy().prop_map(Op::Instantiate),
        1 => Just(Op::FreeInstance),
        1 => Just(Op::FreeInstanceNull),
    ];
    let call = prop_oneof![
        12 => lifecycle,
        14 => sets,
        12 => get_strategy(),
        14 => step,
        3 => status,
        2 => logging,
        5 => state,
        3 => misc,
    ];
    prop_oneof![30 => call.clone(), 1 => call.prop_map(|op| Op::Null(Box::new(op)))]
}

pub fn seq_strategy(max_len: usize) -> impl Strategy<Value = Seq> {
    let first = prop_oneof![12 => Just(Inst {
        name: Name::Plain,
        fmu_type: FMI2_CO_SIMULATION,
        guid: Guid::Right,
        res: Res::Repo,
        funcs: Funcs::Full,
        visible: 0,
        logging_on: 0,
    }), 2 => inst_strategy()];
    // most sequences start initialized, so the stepping states are fuzzed as much as the others
    let init = vec![
        Op::Setup { tol_defined: false, tol: 0.0, start: 0.0, stop_defined: false, stop: 0.0 },
        Op::EnterInit,
        Op::ExitInit,
    ];
    let prefix = prop_oneof![3 => Just(vec![]), 7 => Just(init)];
    (first, prefix, vec(op_strategy(), 1..=max_len)).prop_map(|(first, mut ops, more)| {
        ops.extend(more);
        Seq { first, ops }
    })
}
