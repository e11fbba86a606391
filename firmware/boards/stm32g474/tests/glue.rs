//! Host tests of the board's pure glue: filters against the protocol's own frame kinds, the
//! header words against RM0440's bit layout and a round trip, the amplifier gate, statistics.
use embedded_can::{ExtendedId, Frame, StandardId};
use maglev_board_stm32g474::amplifier::AmplifierGate;
use maglev_board_stm32g474::cycles::CycleStats;
use maglev_board_stm32g474::filters::{RxFilter, accepts, filter_word, rx_filters};
use maglev_board_stm32g474::frame_format::{
    dlc_to_len, len_to_dlc, rx_frame, rx_header, tx_header,
};
use maglev_shared::MAX_MAGNETS;
use maglev_shared::can::frames::{Direction, FD_LENGTHS, FrameKind};
use maglev_shared::can::{BusMode, ProtocolConfig, RawFrame};
use maglev_shared::status::command;

/// Independent reference: would the controller take a frame with this id — its assembler, or
/// its handshake adapter (the plant side's request 0x700 and items 0x702, `docs/can-protocol.md`)?
fn controller_receives(cfg: &ProtocolConfig, id: u16) -> bool {
    if id == 0x700 || id == 0x702 {
        return true;
    }
    let Some(kind) = FrameKind::from_id(id) else {
        return false;
    };
    if kind.direction() != Direction::Sensor {
        return false;
    }
    match (cfg.mode, kind) {
        (BusMode::Classic, FrameKind::MagnetSensor(m)) => (m as usize) < cfg.k(),
        (BusMode::Classic, FrameKind::Accel | FrameKind::AccelFront) => cfg.accel_node,
        (BusMode::Fd, FrameKind::FdSensor) => true,
        (_, FrameKind::SimTruth) => cfg.sim_truth,
        _ => false,
    }
}

#[test]
fn filters_pass_exactly_the_frames_the_controller_receives() {
    for mode in [BusMode::Classic, BusMode::Fd] {
        for k in 1..=MAX_MAGNETS {
            for accel in [false, true] {
                for truth in [false, true] {
                    let cfg = ProtocolConfig::new(mode, k, accel, truth).unwrap();
                    let f = rx_filters(&cfg);
                    for id in 0..0x800u16 {
                        assert_eq!(
                            accepts(&f, id),
                            controller_receives(&cfg, id),
                            "{cfg:?} id {id:#x}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn every_frame_the_plant_side_sends_in_the_handshake_passes_the_filters() {
    use maglev_shared::can::handshake::{
        ConfigSet, HANDSHAKE_VERSION, ID_CFG_ITEM_PLANT, ITEM_COUNT, Initiator, encode_item,
    };
    let std_id = |f: &RawFrame| match f.id() {
        embedded_can::Id::Standard(s) => s.as_raw(),
        embedded_can::Id::Extended(_) => panic!("the handshake uses standard identifiers"),
    };
    let set = ConfigSet {
        version: u32::from(HANDSHAKE_VERSION),
        words: [7; ITEM_COUNT],
    };
    let cfg = ProtocolConfig::new(BusMode::Fd, 4, true, false).unwrap();
    let f = rx_filters(&cfg);
    let request: RawFrame = Initiator::new(set).request().unwrap();
    assert!(accepts(&f, std_id(&request)));
    for i in 0..ITEM_COUNT {
        let item: RawFrame = encode_item(ID_CFG_ITEM_PLANT, &set, i).unwrap();
        assert!(accepts(&f, std_id(&item)), "item {i}");
    }
}

#[test]
fn filter_words_follow_the_reference_manual_layout() {
    // Dual 0x700/0x702 (the handshake) into FIFO 0.
    assert_eq!(filter_word(&RxFilter::Dual(0x700, 0x702)), 0x4F00_0702);
    // Dual 0x170/0x1F0 into FIFO 0: SFT=01, SFEC=001.
    assert_eq!(filter_word(&RxFilter::Dual(0x170, 0x1F0)), 0x4970_01F0);
    // Range 0x180..=0x183: SFT=00.
    assert_eq!(
        filter_word(&RxFilter::Range {
            from: 0x180,
            to: 0x183
        }),
        0x0980_0183
    );
}

#[test]
fn dlc_codes_match_the_fd_length_table() {
    for (dlc, &len) in FD_LENGTHS.iter().enumerate() {
        assert_eq!(len_to_dlc(len), Some(dlc as u8));
        assert_eq!(dlc_to_len(dlc as u8, true), len);
        assert_eq!(dlc_to_len(dlc as u8, false), len.min(8));
    }
    for len in [9, 13, 25, 33, 49, 65] {
        assert_eq!(len_to_dlc(len), None, "{len}");
    }
}

#[test]
fn tx_header_words_and_rx_round_trip() {
    let id = StandardId::new(0x0F0).unwrap();
    let fd = RawFrame::new(id, &[7u8; 16]).unwrap();
    // T0: standard id in bits 28:18; T1: DLC 10 (16 bytes), FDF + BRS.
    assert_eq!(
        tx_header(&fd),
        Some([0x0F0 << 18, 10 << 16 | 1 << 21 | 1 << 20])
    );
    let classic =
        RawFrame::new(StandardId::new(0x1F8).unwrap(), &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap();
    assert_eq!(tx_header(&classic), Some([0x1F8 << 18, 8 << 16]));
    for len in FD_LENGTHS {
        let mut data = [0u8; 64];
        for (i, b) in data.iter_mut().enumerate() {
            *b = i as u8 ^ 0x5A;
        }
        let f = RawFrame::new(id, &data[..len]).unwrap();
        let [r0, r1] = tx_header(&f).unwrap();
        let h = rx_header(r0, r1);
        assert_eq!(
            (h.id, h.extended, h.remote, h.fd, h.brs, h.len),
            (0x0F0, false, false, len > 8, len > 8, len)
        );
        assert_eq!(rx_frame(&h, &data), Some(f), "len {len}");
    }
    let ext = RawFrame::new(ExtendedId::new(0x1234_5678).unwrap(), &[1, 2]).unwrap();
    let [r0, r1] = tx_header(&ext).unwrap();
    let h = rx_header(r0, r1);
    assert!(h.extended);
    assert_eq!(rx_frame(&h, &[1; 64]).unwrap().data(), &[1, 1]);
    // A classic frame whose DLC says 15 carries 8 bytes.
    assert_eq!(rx_header(0x170 << 18, 15 << 16).len, 8);
}

#[test]
fn amplifiers_stay_off_until_the_first_good_command_and_in_the_safe_state() {
    let mut g = AmplifierGate::new();
    assert!(
        !g.update(command::HOLDING | command::FAULT_STALE, false),
        "before any good sample"
    );
    assert!(g.update(command::ACTIVE, false));
    assert!(!g.update(command::ACTIVE, true), "fault input");
    assert!(
        g.update(command::HOLDING | command::FAULT_STALE, false),
        "short hold keeps them on"
    );
    assert!(
        !g.update(command::SAFE_RAMP | command::FAULT_STALE, false),
        "safe state"
    );
    assert!(
        !g.update(command::HOLDING | command::FAULT_STALE, false),
        "not re-armed by a hold"
    );
    assert!(
        g.update(command::ACTIVE, false),
        "re-armed by the recovered law"
    );
}

#[test]
fn cycle_statistics_and_the_status_frame() {
    let mut s = CycleStats::new();
    assert!(s.clone().take().is_none());
    for c in [4000, 5000, 9001] {
        s.record(c);
    }
    let st = s.take().unwrap();
    assert_eq!(
        (st.cycles_min, st.cycles_mean, st.cycles_max),
        (4000, 6000, 9001)
    );
    assert_eq!(s.ticks(), 0);
    let f: RawFrame = st.encode(300).unwrap().frame;
    let d = maglev_shared::can::decode(&f).unwrap();
    let maglev_shared::can::Message::ControllerStatus(back) = d.message else {
        panic!("{d:?}")
    };
    assert_eq!(d.counter, 300u32 as u8);
    // 4-cycle units, rounded up.
    assert_eq!(
        (back.cycles_min, back.cycles_mean, back.cycles_max),
        (4000, 6000, 9004)
    );
}
